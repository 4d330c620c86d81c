"""The crossed-strip robot's kinematic model: joints (q1, q2) to backbone and tip."""

from crossstrip_ros.kinematics import arcs
from crossstrip_ros.kinematics import inverse as _inverse
from crossstrip_ros.kinematics import sections
from crossstrip_ros.kinematics.refine import near, refine
from crossstrip_ros.validation import finite, finite_array, limits, positive
import numpy as np

DEFAULT_Q1_LIMITS = (-0.004, 0.004)
DEFAULT_Q2_LIMITS = (0.020, 0.050)


class CrossStripModel:
    """
    Constant-curvature model of the crossed-elastic-strip robot (Remirez & Webster 2015).

    Two tangent circular arcs leave the base along +z: section 1 (s from 0 to q2) with curvature
    +kappa, section 2 (s from q2 to L) with -kappa, where kappa = 2 q1 / (d L) (paper eq. 4).
    q1 > 0 bends the proximal section toward +x. All lengths in metres, angles in radians.

    Parameters
    ----------
    length : float
        Centreline length L of the sheath (m).
    sheath_inner_diameter : float
        Inner diameter d of the sheath (m).
    length_change : float
        Calibration: the centreline length is L + length_change * q1 (the paper's model, and the
        default, is 0: constant length).
    q1_offset, q2_offset : float
        Calibration: the model uses q1 - q1_offset and q2 - q2_offset (m); 0 by default.
    base_rotation : float
        Calibration: the robot leaves its base turned by this angle (rad) from +z toward +x,
        in the bending plane; every position and heading turns with it. 0 by default.
    friction_bias : float
        Calibration: section 2's share of the inserted strip lags eq. 2's by this much (m),
        the same after every dithered goal; section 1 takes it (see
        :mod:`~crossstrip_ros.kinematics.sections`). 0 by default.
    contact_loss, contact_length : float
        Calibration: each section's curvature falls by the fraction contact_loss at the
        crossover disc, recovering over contact_length (m). 0 and 4 mm by default.

    With friction_bias and contact_loss 0 (the defaults) the sections are the paper's equal
    arcs, in closed form; otherwise positions are integrated and the inverse kinematics
    refines the closed-form solutions (:mod:`~crossstrip_ros.kinematics.refine`).

    """

    def __init__(self, length=0.078, sheath_inner_diameter=0.004, length_change=0.0,
                 q1_offset=0.0, q2_offset=0.0, base_rotation=0.0, friction_bias=0.0,
                 contact_loss=0.0, contact_length=0.004):
        self.length = positive('length', length)
        self.sheath_inner_diameter = positive('sheath_inner_diameter', sheath_inner_diameter)
        self.length_change = finite('length_change', length_change)
        self.q1_offset = finite('q1_offset', q1_offset)
        self.q2_offset = finite('q2_offset', q2_offset)
        self.base_rotation = finite('base_rotation', base_rotation)
        self.friction_bias = finite('friction_bias', friction_bias)
        self.contact_loss = finite('contact_loss', contact_loss)
        if not 0.0 <= self.contact_loss < 1.0:
            raise ValueError(f'contact_loss must lie in [0, 1), got {contact_loss!r}')
        self.contact_length = positive('contact_length', contact_length)
        if self.contact_length < sections.MIN_CONTACT_LENGTH:
            raise ValueError(f'contact_length must be at least {sections.MIN_CONTACT_LENGTH} m,'
                             f' got {contact_length!r}')
        self._turn = np.exp(1j * self.base_rotation)      # P = z + i x turns by e^{i angle}
        self.refined = bool(self.friction_bias or self.contact_loss)
        # The paper's arcs with the same length, offsets and base: the closed-form start of
        # the refined inverse kinematics.
        self.arcs = CrossStripModel(length, sheath_inner_diameter, length_change, q1_offset,
                                    q2_offset, base_rotation) if self.refined else self

    def __repr__(self):
        extra = ''.join(f', {name}={getattr(self, name)!r}'
                        for name in ('length_change', 'q1_offset', 'q2_offset', 'base_rotation',
                                     'friction_bias', 'contact_loss')
                        if getattr(self, name))
        if self.contact_loss:
            extra += f', contact_length={self.contact_length!r}'
        return (f'CrossStripModel(length={self.length!r}, '
                f'sheath_inner_diameter={self.sheath_inner_diameter!r}{extra})')

    # -- joint space ---------------------------------------------------------------------------

    def centreline_length(self, q1):
        """Return the centreline length L + length_change * (q1 - q1_offset) (m)."""
        return self.length + self.length_change * (finite_array('q1', q1) - self.q1_offset)

    def curvature(self, q1):
        """Return the curvature kappa = 2 q1 / (d L) of both sections (1/m) (paper eq. 4)."""
        q1 = finite_array('q1', q1)
        return 2.0 * (q1 - self.q1_offset) / (self.sheath_inner_diameter
                                              * self.centreline_length(q1))

    def insertion(self, kappa):
        """Return q1 for a curvature kappa (the inverse of :meth:`curvature`)."""
        kappa = finite_array('kappa', kappa)
        d, epsilon = self.sheath_inner_diameter, self.length_change
        # kappa d (L + epsilon q) / 2 = q, with q = q1 - q1_offset.
        return kappa * d * self.length / (2.0 - kappa * d * epsilon) + self.q1_offset

    def _joints(self, q1, q2):
        """Return (kappa, q2 - q2_offset, centreline length) after checking the joints."""
        q1 = finite_array('q1', q1)
        q2 = finite_array('q2', q2) - self.q2_offset
        length = self.centreline_length(q1)
        if np.any(length <= 0.0):
            raise ValueError(f'q1 = {q1!r} m makes the centreline length non-positive')
        if np.any((q2 < 0.0) | (q2 > length)):
            raise ValueError(f'q2 - q2_offset must lie in [0, length] m, got {q2!r}')
        kappa = 2.0 * (q1 - self.q1_offset) / (self.sheath_inner_diameter * length)
        if self.friction_bias and np.any((q2 <= 0.0) | (q2 >= length)):
            raise ValueError(f'q2 - q2_offset must lie in (0, length) m with a friction_bias, '
                             f'got {q2!r}')
        return kappa, q2, length

    def _refined_tip(self, q1, q2):
        """Return the refined tip (..., 2) without checking the joints (the IK's hot path)."""
        q = np.asarray(q1, dtype=float) - self.q1_offset
        position = sections.tip_complex(
            q, np.asarray(q2, dtype=float) - self.q2_offset, self.length + self.length_change * q,
            self.sheath_inner_diameter, self.friction_bias, self.contact_loss,
            self.contact_length) * self._turn
        return np.stack((position.imag, position.real), axis=-1)

    def _sections(self, q1, q2):
        """Return the arguments of the refined sections' functions after checking the joints."""
        _, crossover, length = self._joints(q1, q2)
        return (finite_array('q1', q1) - self.q1_offset, crossover, length,
                self.sheath_inner_diameter, self.friction_bias, self.contact_loss,
                self.contact_length)

    # -- forward kinematics --------------------------------------------------------------------

    def tip(self, q1, q2):
        """
        Return the tip position.

        Parameters
        ----------
        q1, q2 : array_like
            Joint values (m); they broadcast against each other.

        Returns
        -------
        ndarray, shape (..., 2)
            (x, z) of the tip in metres.

        """
        if self.refined:
            position = sections.tip_complex(*self._sections(q1, q2)) * self._turn
        else:
            kappa, q2, length = self._joints(q1, q2)
            position = arcs.tip_complex(kappa, q2, length) * self._turn
        return np.stack((position.imag, position.real), axis=-1)

    def tip_heading(self, q1, q2):
        """Return the tip tangent angle kappa (2 q2 - L) + base_rotation, from +z to +x (rad)."""
        if self.refined:
            q, crossover, length, diameter, bias, loss, reach = self._sections(q1, q2)
            kappa_1, kappa_2 = sections.curvatures(q, crossover, length, diameter, bias)
            return sections.angle(length, crossover, kappa_1, kappa_2, loss, reach) + \
                self.base_rotation
        kappa, q2, length = self._joints(q1, q2)
        return arcs.tip_heading(kappa, q2, length) + self.base_rotation

    def tip_jacobian(self, q1, q2):
        """
        Return the Jacobian of the tip with respect to the joints.

        Analytic for the paper's arcs; with refined sections, by central differences of
        :meth:`tip` (1e-9 relative).

        Returns
        -------
        ndarray, shape (..., 2, 2)
            ``J[..., i, j] = d tip_i / d q_j`` with tip = (x, z) and q = (q1, q2).

        """
        if self.refined:
            self._joints(q1, q2)
            return sections.central_differences(self._refined_tip, q1, q2)
        kappa, q2, length = self._joints(q1, q2)
        d_kappa, d_q2 = arcs.tip_partials(kappa, q2, length)
        epsilon = self.length_change
        q1_effective = 0.5 * kappa * self.sheath_inner_diameter * length
        kappa_per_q1 = 2.0 / (self.sheath_inner_diameter * length) * (
            1.0 - q1_effective * epsilon / length)
        # A longer robot extends the tip along its tangent: dP/dL = exp(i phi(L)).
        d_q1 = d_kappa * kappa_per_q1 + epsilon * np.exp(1j * kappa * (2.0 * q2 - length))
        d_q1, d_q2 = d_q1 * self._turn, d_q2 * self._turn
        return np.stack((np.stack((d_q1.imag, d_q2.imag), axis=-1),
                         np.stack((d_q1.real, d_q2.real), axis=-1)), axis=-2)

    def backbone(self, q1, q2, n=50):
        """
        Return n equally spaced backbone points of one configuration.

        Returns
        -------
        ndarray, shape (n, 3)
            (x, z, phi) at s = 0 ... L inclusive (L the centreline length at q1); phi is the
            tangent angle from +z toward +x.

        """
        if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 2:
            raise ValueError(f'n must be an integer >= 2, got {n!r}')
        if np.ndim(q1) or np.ndim(q2):
            raise ValueError('backbone takes one configuration: q1 and q2 must be scalars')
        length = float(self.centreline_length(q1))
        return self.backbone_at(q1, q2, np.linspace(0.0, length, int(n)))

    def backbone_at(self, q1, q2, s):
        """
        Return backbone points of one configuration at the arc lengths ``s``.

        Returns
        -------
        ndarray, shape (len(s), 3)
            (x, z, phi) at each s in [0, L].

        """
        kappa, crossover, length = self._joints(q1, q2)
        if kappa.ndim or crossover.ndim:
            raise ValueError('backbone takes one configuration: q1 and q2 must be scalars')
        s = finite_array('s', s)
        if np.any((s < 0.0) | (s > length * (1.0 + 1e-12))):
            raise ValueError(f's must lie in [0, length={float(length)}] m')
        if self.refined:
            position, phi = sections.backbone_complex(np.atleast_1d(s), *self._sections(q1, q2))
        else:
            position, phi = arcs.backbone_complex(float(kappa), float(crossover),
                                                  np.atleast_1d(s))
        position = position * self._turn
        return np.stack((position.imag, position.real, phi + self.base_rotation), axis=-1)

    def workspace(self, q1_limits=DEFAULT_Q1_LIMITS, q2_limits=DEFAULT_Q2_LIMITS, n1=41, n2=31):
        """
        Sample the tip over a grid of joint values.

        Returns
        -------
        q1 : ndarray, shape (n1,)
        q2 : ndarray, shape (n2,)
        tips : ndarray, shape (n1, n2, 2)
            ``tips[i, j]`` is (x, z) at (q1[i], q2[j]).

        """
        q1_limits = limits('q1_limits', q1_limits)
        q2_limits = limits('q2_limits', q2_limits, lower=self.q2_offset,
                           upper=self.q2_offset + self.length)
        q1 = np.linspace(*q1_limits, int(n1))
        q2 = np.linspace(*q2_limits, int(n2))
        return q1, q2, self.tip(q1[:, None], q2[None, :])

    # -- inverse kinematics --------------------------------------------------------------------

    def inverse(self, x, z, q1_limits=DEFAULT_Q1_LIMITS, q2_limits=DEFAULT_Q2_LIMITS,
                current=None):
        """
        Find the joints that put the tip at (x, z), within the joint limits.

        Every solution inside the limits is found; the one nearest ``current`` (q1, q2), or
        the middle of the limits when ``current`` is None, is returned. A goal outside the
        workspace comes back with ``reachable = False``, the nearest reachable tip point in
        ``nearest`` and the joints that reach it in ``q1``, ``q2``.

        Returns
        -------
        IKSolution

        """
        x, z = finite('x', x), finite('z', z)
        q1_limits = limits('q1_limits', q1_limits)
        q2_limits = limits('q2_limits', q2_limits, lower=self.q2_offset,
                           upper=self.q2_offset + self.length)
        if current is None:
            current = (0.5 * sum(q1_limits), 0.5 * sum(q2_limits))
        elif len(current) != 2:
            raise ValueError(f'current must be (q1, q2), got {current!r}')
        current = (finite('current q1', current[0]),
                   finite('current q2', current[1]))
        model = self.arcs
        solution = _inverse.solve(
            goal=(x, z), length=model.length, diameter=model.sheath_inner_diameter,
            q1_limits=q1_limits, q2_limits=q2_limits, current=current,
            length_change=model.length_change, q1_offset=model.q1_offset,
            q2_offset=model.q2_offset, base_rotation=model.base_rotation)
        if not self.refined:
            return solution
        return refine(self, solution, (x, z), q1_limits, q2_limits, current)

    def follow(self, x, z, q1_limits, q2_limits, previous):
        """
        Return the IK solution next to ``previous`` (q1, q2): a path's next point.

        The same as :meth:`inverse` with ``current=previous`` for the paper's arcs; with
        refined sections, Newton's method from ``previous`` when it reaches the point (the
        full search otherwise), which keeps following a path fast.
        """
        if self.refined:
            solution = near(self, (finite('x', x), finite('z', z)), previous, q1_limits,
                            q2_limits)
            if solution is not None:
                return solution
        return self.inverse(x, z, q1_limits, q2_limits, current=previous)
