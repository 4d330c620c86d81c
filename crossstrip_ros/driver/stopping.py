"""
How an axis stops: a braking ramp, then a hold or a disable, judged at standstill.

Every stop path of the driver is one :class:`Stop`: cancel, abort and an empty trajectory
brake on the profile deceleration (the halt bit) and then hold where the slide stands; enable
false, lifecycle deactivate / cleanup / shutdown and the signals quick-stop and then disable.
The power stage is switched off only once the slide stands still -- the drive's own word
(statusword bit 10 in quick stop), or its position unchanged over a few feedback periods -- or
once the stop's deadline, the ramp's time from the profile plus a margin, has passed.
"""

from dataclasses import dataclass
import enum

STOP_MARGIN = 0.5          # s a stop may take beyond its ramp's own time before it is late
STANDSTILL_PERIODS = 3     # feedback periods without motion that count as standstill
STANDSTILL_COUNTS = 2      # counts of jitter that still count as no motion


class Ramp(enum.Enum):
    """The braking ramp of a stop."""

    PROFILE = 'profile deceleration'
    QUICK_STOP = 'quick stop'


class After(enum.Enum):
    """What follows standstill."""

    HOLD = 'hold'
    DISABLE = 'disable'


@dataclass
class Stop:
    """One axis's stop under way (times on the monotonic clock)."""

    ramp: Ramp
    after: After
    started: float
    deadline: float
    position: float = None     # m, where the slide was when the stop was asked for

    def late(self, now):
        """Return True once the stop has taken longer than its ramp allows."""
        return now > self.deadline


def stop_time(speed, deceleration, feedback_period):
    """Return the time a stop from ``speed`` (m/s) on ``deceleration`` (m/s^2) may take."""
    return abs(speed) / deceleration + STOP_MARGIN + STANDSTILL_PERIODS * feedback_period


def braking_distance(speed, deceleration):
    """Return the distance (m) braking from ``speed`` at ``deceleration`` covers."""
    return speed * speed / (2.0 * deceleration)


class StandstillWatch:
    """
    When a slide last moved, from its feedback: positions (counts) and their arrival times.

    Position jitter up to :data:`STANDSTILL_COUNTS` is no motion. :meth:`still` says whether
    the feedback since a given instant shows the slide at rest for ``STANDSTILL_PERIODS``
    feedback periods -- frames that stop coming never make a standstill.
    """

    def __init__(self, feedback_period):
        self.quiet = STANDSTILL_PERIODS * feedback_period
        self._position = None
        self.moved_at = None       # arrival of the frame that last showed motion
        self.latest = None         # arrival of the latest frame

    def update(self, position, arrival):
        """Take a position (counts) that arrived at ``arrival`` (s)."""
        if self._position is None or abs(position - self._position) > STANDSTILL_COUNTS:
            self._position, self.moved_at = position, arrival
        self.latest = arrival

    def still(self, since):
        """Return True if the frames after ``since`` show no motion for long enough."""
        if self.latest is None:
            return False
        return self.latest - max(self.moved_at, since) >= self.quiet
