"""
The physical robot behind the simulated slides: what the tip really does (no ROS).

The paper's model assumes what its discussion then names as the error sources; this plant has
them, each as small and as simple as the mechanism suggests:

- **friction at the crossover disc.** The inserted strip length q1 should spread over the two
  sections in proportion to their lengths (eq. 2): section 2's share delta2* = (l2 / L) q1.
  To get there the strip must slide through the disc, against friction, so section 2's share
  lags: delta2 = PI[delta2*], a Prandtl-Ishlinskii sum of play operators (rate-independent,
  with memory), and section 1 takes the rest, delta1 = q1 - delta2. Pushing q1 in overfills
  section 1, pulling it out empties section 1 first -- hysteresis in the pose, worst where
  section 1 is short (small q2), as the paper saw. What the dither does here: excursions of
  +/-A in q1 move delta2* by +/-(l2/L) A; every operator whose threshold is smaller is wiped
  and left on the side of the last move (up, since the dither ends q1 - A -> q1). The pose
  after the dither then no longer depends on how it was approached (repeatability), though it
  keeps the bias of that last direction.
- **the disc's own drag**: moving the disc drags strip with it, a play operator on q2 whose
  lag adds to section 2's share (the q1 dither does not wipe it).
- **length change with q1**: inserting one strip lengthens the centreline, L + epsilon q1.
- **sections that are not circular arcs**: near the crossover disc the strips leave the sheath
  wall, and the curvature drops there (by ``contact_loss``, recovering over ``contact_length``,
  exponentially or, ``contact_shape: gaussian``, as a bell); and strips whose stiffness varies
  along their length bend more at one end (``stiffness_taper``: the curvature times
  1 + taper (s / L - 1/2)).
- **an effective strip offset** other than the sheath's inner diameter (the strips' own width).
- **a small base misalignment**: turned in the bending plane and tilted out of it.
- **out-of-plane motion growing toward small q2**: the strips' small torque about the robot's
  axis bends it out of the plane, in proportion to the in-plane curvature, most when the
  crossover is near the base.

Positions are in the base frame ``crossstrip_base`` (x in the bending plane, y out of it, z
along the sheath), metres.
"""

from dataclasses import dataclass, fields
import math

from crossstrip_ros.kinematics import CrossStripModel
from crossstrip_ros.plant.hysteresis import PlayOperators
from crossstrip_ros.validation import finite, positive
import numpy as np

_SAMPLES = 241          # backbone integration points (about 0.3 mm apart)
CONTACT_SHAPES = ('exponential', 'gaussian')


@dataclass(frozen=True)
class PlantParameters:
    """The physical robot (SI units); the defaults reproduce the paper's errors."""

    length: float = 0.078                  # centreline L at q1 = 0 (m)
    strip_offset: float = 0.0046           # effective d of the strips (m); nominal 0.004
    length_change: float = 0.35            # centreline L + length_change * q1
    q1_offset: float = 0.0002              # slide zero vs the straight robot (m)
    q2_offset: float = -0.0008             # slide zero vs the disc (m)
    friction_thresholds: tuple = (0.000015, 0.000035, 0.000065)   # of delta2 (m)
    friction_weights: tuple = (0.4, 0.35, 0.25)
    disc_drag_threshold: float = 0.0004    # of q2 (m)
    disc_drag: float = 0.03                # delta2 per metre of disc lag
    contact_loss: float = 0.4              # curvature lost at the disc (fraction)
    contact_length: float = 0.004          # m over which it recovers
    base_rotation: float = 0.04            # rad, in the bending plane (+z toward +x)
    base_tilt: float = 0.002               # rad, out of the plane (+z toward +y)
    out_of_plane: float = 0.06             # out-of-plane per in-plane curvature at q2 = 20 mm
    out_of_plane_decay: float = 0.011      # m of q2 over which it falls by e
    contact_shape: str = 'exponential'     # how the lost curvature recovers: or 'gaussian'
    stiffness_taper: float = 0.0           # curvature times 1 + taper (s / L - 1/2)

    def __post_init__(self):
        if self.contact_shape not in CONTACT_SHAPES:
            raise ValueError('contact_shape must be ' + ' or '.join(
                repr(shape) for shape in CONTACT_SHAPES) + f', got {self.contact_shape!r}')
        for item in fields(self):
            value = getattr(self, item.name)
            if item.name == 'contact_shape':
                continue
            if isinstance(value, tuple):
                for element in value:
                    finite(item.name, element)
            else:
                finite(item.name, value)
        positive('length', self.length)
        positive('strip_offset', self.strip_offset)
        positive('contact_length', self.contact_length)
        positive('out_of_plane_decay', self.out_of_plane_decay)

    @classmethod
    def from_mapping(cls, values):
        """Build from a dict (a YAML file's); unknown names are an error that names them."""
        known = {item.name for item in fields(cls)}
        unknown = sorted(set(values) - known)
        if unknown:
            raise ValueError(f'unknown plant parameters {unknown} (known: {sorted(known)})')
        return cls(**{k: tuple(v) if isinstance(v, list) else v for k, v in values.items()})

    @classmethod
    def from_yaml(cls, path):
        """Read the plant's parameters from a YAML file (a mapping of the names above)."""
        import yaml

        with open(path) as handle:
            values = yaml.safe_load(handle) or {}
        if not isinstance(values, dict):
            raise ValueError(f'{path}: expected a mapping of plant parameters')
        return cls.from_mapping(values)


class PhysicalRobot:
    """
    The robot's true shape as the slides move: call :meth:`update` with every new position.

    Parameters
    ----------
    parameters : PlantParameters
    q1, q2 : float
        The slides' physical joints at the start (m); the strip starts relaxed there.

    """

    def __init__(self, parameters=PlantParameters(), q1=0.0, q2=0.035):
        self.parameters = parameters
        p = parameters
        self.q1, self.q2 = float(q1), float(q2)
        self._friction = PlayOperators(p.friction_thresholds, p.friction_weights,
                                       self._ideal_share(self.q1, self.q2))
        self._drag = PlayOperators([p.disc_drag_threshold], [1.0], self.q2)

    def _lengths(self, q1, q2):
        p = self.parameters
        length = p.length + p.length_change * (q1 - p.q1_offset)
        crossover = min(max(q2 - p.q2_offset, 1e-4), length - 1e-4)
        return length, crossover

    def _ideal_share(self, q1, q2):
        """delta2* = (l2 / L) q1: section 2's share of the inserted length (eq. 2)."""
        length, crossover = self._lengths(q1, q2)
        return (length - crossover) / length * (q1 - self.parameters.q1_offset)

    def update(self, q1, q2):
        """Move the slides to (q1, q2) (m): the friction follows, with its memory."""
        self.q1, self.q2 = float(q1), float(q2)
        self._friction.update(self._ideal_share(self.q1, self.q2))
        self._drag.update(self.q2)

    @property
    def shares(self):
        """Return (delta1, delta2): how the inserted length is split between the sections."""
        p = self.parameters
        drag = p.disc_drag * (self.q2 - self._drag.output)
        delta2 = self._friction.output + drag
        return self.q1 - p.q1_offset - delta2, delta2

    def backbone(self, samples=_SAMPLES):
        """
        Return the backbone from base to tip.

        Returns
        -------
        s : ndarray, shape (samples,)
            Arc length of each point (m), 0 ... the centreline length; the crossover
            appears twice (the end of section 1 and the start of section 2).
        points : ndarray, shape (samples, 3)
            (x, y, z) in the base frame (m).

        """
        p = self.parameters
        length, crossover = self._lengths(self.q1, self.q2)
        delta1, delta2 = self.shares
        # A sample on each side of the crossover: the curvature jumps there, and a trapezoid
        # across the jump would bend the distal section by a spurious few mrad.
        proximal_count = max(2, round(samples * crossover / length))
        s = np.concatenate((np.linspace(0.0, crossover, proximal_count),
                            np.linspace(crossover, length, max(2, samples - proximal_count))))
        proximal = np.arange(len(s)) < proximal_count
        kappa = np.where(proximal, 2.0 * delta1 / (p.strip_offset * crossover),
                         -2.0 * delta2 / (p.strip_offset * (length - crossover)))
        distance = np.abs(s - crossover) / p.contact_length
        kappa *= 1.0 - p.contact_loss * (np.exp(-distance) if p.contact_shape == 'exponential'
                                         else np.exp(-distance * distance))
        kappa *= 1.0 + p.stiffness_taper * (s / length - 0.5)
        twist = p.out_of_plane * math.exp(-(self.q2 - 0.020) / p.out_of_plane_decay)
        ds = np.diff(s)
        phi = p.base_rotation + np.concatenate(
            ([0.0], np.cumsum(0.5 * (kappa[1:] + kappa[:-1]) * ds)))
        bend = twist * np.abs(kappa)
        psi = p.base_tilt + np.concatenate(
            ([0.0], np.cumsum(0.5 * (bend[1:] + bend[:-1]) * ds)))
        tangent = np.stack((np.sin(phi) * np.cos(psi), np.sin(psi), np.cos(phi) * np.cos(psi)),
                           axis=-1)
        points = np.concatenate((np.zeros((1, 3)), np.cumsum(
            0.5 * (tangent[1:] + tangent[:-1]) * ds[:, None], axis=0)))
        return s, points

    def tip(self):
        """Return the position of the tip, (x, y, z) in the base frame (m)."""
        return self.backbone()[1][-1]

    def marks(self, s_nominal):
        """
        Return the points drawn on the sheath at nominal arc lengths ``s_nominal`` (m).

        The marks stretch with the centreline (a mark at s0 sits at s0 (L + e q1) / L).
        """
        s, points = self.backbone()
        stretched = np.asarray(s_nominal, dtype=float) * s[-1] / self.parameters.length
        return np.stack([np.interp(stretched, s, points[:, i]) for i in range(3)], axis=-1)


class IdealRobot:
    """The paper's model as the plant (exact: every error the stack shows is its own)."""

    def __init__(self, model=None, q1=0.0, q2=0.035):
        self.model = model or CrossStripModel()
        self.q1, self.q2 = float(q1), float(q2)

    def update(self, q1, q2):
        """Move the slides to (q1, q2) (m)."""
        self.q1, self.q2 = float(q1), float(q2)

    def backbone(self, samples=_SAMPLES):
        """Return (s, points) like :meth:`PhysicalRobot.backbone` (y = 0)."""
        q2 = min(max(self.q2, self.model.q2_offset), self.model.q2_offset + self.model.length)
        length = float(self.model.centreline_length(self.q1))
        s = np.linspace(0.0, length, samples)
        shape = self.model.backbone_at(self.q1, q2, s)
        return s, np.stack((shape[:, 0], np.zeros(len(s)), shape[:, 1]), axis=-1)

    def tip(self):
        """Return the position of the tip, (x, 0, z) (m)."""
        return self.backbone()[1][-1]

    def marks(self, s_nominal):
        """Return the points at nominal arc lengths (m)."""
        s, points = self.backbone()
        stretched = np.asarray(s_nominal, dtype=float) * s[-1] / self.model.length
        return np.stack([np.interp(stretched, s, points[:, i]) for i in range(3)], axis=-1)
