"""
Closed-form geometry of two tangent arcs of opposite curvature (paper eqs. 1-4).

All functions take the curvature ``kappa`` (1/m), the crossover arc length ``q2`` (m) and the
centreline length ``length`` (m), broadcast over arrays, and stay exact and smooth through
``kappa = 0``.

The planar backbone is handled as a complex number ``P = z + i x``: a unit tangent at angle
``phi`` from +z toward +x is then ``exp(i phi)``. With ``g(s) = s`` on section 1 and
``g(s) = 2 q2 - s`` on section 2, the tangent angle is ``phi(s) = kappa g(s)`` and

    P(s) = E(s)                       for s <= q2,
    P(s) = 2 E(q2) - E(2 q2 - s)      for s >= q2,

where ``E(b) = integral_0^b exp(i kappa t) dt = b sinc(kappa b / 2) exp(i kappa b / 2)`` is the
chord of a single arc. Everything below follows from that one identity.
"""

import cmath
import math

import numpy as np

# Below this |v| the Taylor series of 1 - sinc(v) and of its slope are used: their next terms
# are below 1e-17 relative there, while the closed forms lose digits to cancellation.
SERIES_LIMIT = 0.05


def one_minus_sinc_series(v2):
    """Return 1 - sinc(v) from v**2 by its Taylor series (for |v| < SERIES_LIMIT)."""
    return v2 * (1.0 / 6.0 - v2 * (1.0 / 120.0 - v2 * (1.0 / 5040.0 - v2 / 362880.0)))


def sinc_slope_series(v):
    """Return (sin v - v cos v) / v**2 = -d sinc / dv by its Taylor series (small |v|)."""
    v2 = v * v
    return v * (1.0 / 3.0 - v2 * (1.0 / 30.0 - v2 * (1.0 / 840.0 - v2 / 45360.0)))


def one_minus_sinc(v):
    """Return 1 - sin(v) / v for a scalar, without cancellation near 0."""
    if -SERIES_LIMIT < v < SERIES_LIMIT:
        return one_minus_sinc_series(v * v)
    return 1.0 - math.sin(v) / v


def sinc_slope(v):
    """Return (sin v - v cos v) / v**2 for a scalar, without cancellation near 0."""
    if -SERIES_LIMIT < v < SERIES_LIMIT:
        return sinc_slope_series(v)
    return (math.sin(v) - v * math.cos(v)) / (v * v)


def sinc(v):
    """Return sin(v) / v, with the limit 1 at v = 0 (unnormalised, unlike numpy.sinc)."""
    v = np.asarray(v, dtype=float)
    safe = np.where(v == 0.0, 1.0, v)
    return np.where(v == 0.0, 1.0, np.sin(safe) / safe)


def _sinc_slope_array(v):
    """Return (sin v - v cos v) / v**2 = -d sinc / dv over an array."""
    v = np.asarray(v, dtype=float)
    small = np.abs(v) < SERIES_LIMIT
    safe = np.where(small, 1.0, v)
    exact = (np.sin(safe) - safe * np.cos(safe)) / (safe * safe)
    return np.where(small, sinc_slope_series(v), exact)


def chord(kappa, b):
    """Return E(b): the complex chord z + i x of an arc of length b and curvature kappa."""
    half = 0.5 * kappa * b
    return b * sinc(half) * np.exp(1j * half)


def _chord_d_kappa(kappa, b):
    """Return dE(b)/dkappa."""
    half = 0.5 * kappa * b
    return 0.5 * b * b * np.exp(1j * half) * (1j * sinc(half) - _sinc_slope_array(half))


def chord_scalar(kappa, b):
    """Return E(b) for scalars: :func:`chord` with math and cmath (the IK's hot path)."""
    half = 0.5 * kappa * b
    return b * (1.0 - one_minus_sinc(half)) * cmath.exp(1j * half)


def tip_scalar(kappa, q2, length):
    """Return the tip z + i x for scalars: :func:`tip_complex` with math and cmath."""
    return 2.0 * chord_scalar(kappa, q2) - chord_scalar(kappa, 2.0 * q2 - length)


def tip_complex(kappa, q2, length):
    """Return the tip as the complex number z + i x."""
    return 2.0 * chord(kappa, q2) - chord(kappa, 2.0 * q2 - length)


def tip_heading(kappa, q2, length):
    """Return the tangent angle at the tip, from +z toward +x (rad)."""
    return kappa * (2.0 * q2 - length)


def tip_partials(kappa, q2, length):
    """Return (dP/dkappa, dP/dq2) of the complex tip P = z + i x."""
    mirror = 2.0 * q2 - length
    d_kappa = 2.0 * _chord_d_kappa(kappa, q2) - _chord_d_kappa(kappa, mirror)
    d_q2 = 2.0 * (np.exp(1j * kappa * q2) - np.exp(1j * kappa * mirror))
    return d_kappa, d_q2


def backbone_complex(kappa, q2, s):
    """Return (P(s), phi(s)) along the backbone for one configuration; s is an array."""
    s = np.asarray(s, dtype=float)
    proximal = s <= q2
    g = np.where(proximal, s, 2.0 * q2 - s)
    position = np.where(proximal, chord(kappa, s), 2.0 * chord(kappa, q2) - chord(kappa, g))
    return position, kappa * g
