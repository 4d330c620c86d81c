"""
Sections that are not the paper's equal arcs: what a calibration may add to the model.

Two effects of real strips, each with a default that gives the paper's model back exactly:

- **the friction's bias** ``friction_bias`` b (m of strip). Eq. 2 spreads the inserted length
  q = q1 - q1_offset over the sections in proportion to their lengths. The strip slides
  through the crossover disc against friction, so section 2's share lags; the dither ends
  every goal pushing q1 in, so the lag is the same after every goal: section 2 gets
  (l2 / L') q - b and section 1 (l1 / L') q + b, and the curvatures become
  kappa_1 = kappa + 2 b / (d l1) and kappa_2 = kappa - 2 b / (d l2).
- **curvature lost at the disc** ``contact_loss`` c (fraction) over ``contact_length`` lam (m):
  near the disc the strips leave the sheath wall; each section's curvature there is
  kappa_i (1 - c exp(-|s - l1| / lam)).

The tangent angle phi(s) has a closed form; positions are the integral of exp(i phi) (the
complex P = z + i x, as in :mod:`~crossstrip_ros.kinematics.arcs`) by Gauss-Legendre
quadrature on each section. The integrand is entire: with NODES nodes the tip is within
1e-12 m of the exact integral for contact_length >= MIN_CONTACT_LENGTH (tested against an
adaptive quadrature).
"""

import numpy as np

NODES = 48
MIN_CONTACT_LENGTH = 1e-3        # m: shorter losses would need more nodes
_X, _W = np.polynomial.legendre.leggauss(NODES)
_H = 0.5 * (1.0 + _X)             # the nodes on [0, 1]
_DIFFERENCE_STEP = 1e-7          # m: the Jacobian's central differences (error ~1e-9 relative)


def curvatures(q, crossover, length, diameter, bias):
    """Return (kappa_1, kappa_2) of the sections (1/m); kappa_2 bends the other way."""
    kappa = 2.0 * q / (diameter * length)
    return (kappa + 2.0 * bias / (diameter * crossover),
            kappa - 2.0 * bias / (diameter * (length - crossover)))


def _lost(t, loss, reach):
    """Return the integral of loss exp(-tau / reach) over tau in [0, t]."""
    return loss * reach * -np.expm1(-t / reach)


def angle(s, crossover, kappa_1, kappa_2, loss, reach):
    """Return phi(s), the tangent angle from +z toward +x (rad), before the base rotation."""
    s = np.asarray(s, dtype=float)
    proximal = s <= crossover
    near = np.minimum(s, crossover)
    # Section 1: kappa_1 (s - the loss integrated from the disc back to s).
    phi_1 = kappa_1 * (near - (_lost(crossover, loss, reach)
                               - _lost(crossover - near, loss, reach)))
    far = np.maximum(s - crossover, 0.0)
    phi_2 = kappa_1 * (crossover - _lost(crossover, loss, reach)) \
        - kappa_2 * (far - _lost(far, loss, reach))
    return np.where(proximal, phi_1, phi_2)


def _integral(a, b, crossover, kappa_1, kappa_2, loss, reach):
    """Return the integral of exp(i phi) over [a, b] within one section (arrays broadcast)."""
    a, b = np.asarray(a, dtype=float)[..., None], np.asarray(b, dtype=float)[..., None]
    half = 0.5 * (b - a)
    t = 0.5 * (a + b) + half * _X
    phi = angle(t, crossover[..., None], kappa_1[..., None], kappa_2[..., None], loss, reach)
    return np.sum(half * _W * np.exp(1j * phi), axis=-1)


def tip_complex(q, crossover, length, diameter, bias, loss, reach):
    """Return the tip P = z + i x (before the base rotation); arrays broadcast."""
    q, crossover, length = (np.asarray(v, dtype=float)[..., None]
                            for v in (q, crossover, length))
    kappa_1, kappa_2 = curvatures(q, crossover, length, diameter, bias)
    distal = length - crossover
    # Section 1 at s = crossover * _H, section 2 at crossover + distal * _H: phi in closed form
    # (:func:`angle`, written out for the nodes: this is the hot path of the IK).
    phi_1 = kappa_1 * crossover * _H
    phi_crossover = kappa_1 * crossover
    phi_2 = -kappa_2 * distal * _H
    if loss:
        lost_1 = np.exp(-crossover / reach)
        phi_1 = phi_1 - kappa_1 * loss * reach * (np.exp(-crossover * (1.0 - _H) / reach)
                                                  - lost_1)
        phi_crossover = phi_crossover - kappa_1 * loss * reach * (1.0 - lost_1)
        phi_2 = phi_2 - kappa_2 * loss * reach * np.expm1(-distal * _H / reach)
    phi_2 = phi_2 + phi_crossover
    return 0.5 * (crossover[..., 0] * (np.exp(1j * phi_1) @ _W)
                  + distal[..., 0] * (np.exp(1j * phi_2) @ _W))


def backbone_complex(s, q, crossover, length, diameter, bias, loss, reach):
    """Return (P(s), phi(s)) along one configuration's backbone; ``s`` is an array."""
    s = np.asarray(s, dtype=float)
    kappa_1, kappa_2 = curvatures(float(q), float(crossover), float(length), diameter, bias)
    crossover_, k1, k2 = (np.full(s.shape, v) for v in (crossover, kappa_1, kappa_2))
    proximal = np.minimum(s, crossover)
    position = _integral(np.zeros(s.shape), proximal, crossover_, k1, k2, loss, reach) + \
        _integral(crossover_, np.maximum(s, crossover), crossover_, k1, k2, loss, reach)
    return position, angle(s, crossover, kappa_1, kappa_2, loss, reach)


def central_differences(tip, q1, q2):
    """
    Return the (..., 2, 2) Jacobian of ``tip(q1, q2)`` -> (..., 2) by central differences.

    ``tip`` is called once, on the four offset configurations stacked on a first axis.
    """
    h = _DIFFERENCE_STEP
    q1, q2 = np.broadcast_arrays(np.asarray(q1, dtype=float), np.asarray(q2, dtype=float))
    steps = np.array([[h, 0.0], [-h, 0.0], [0.0, h], [0.0, -h]]).reshape(
        (4, 2) + (1,) * q1.ndim)
    tips = tip(q1 + steps[:, 0], q2 + steps[:, 1])
    d_q1 = (tips[0] - tips[1]) / (2.0 * h)
    d_q2 = (tips[2] - tips[3]) / (2.0 * h)
    return np.stack((d_q1, d_q2), axis=-1)
