"""Joint units to drive counts and back: counts = (q - offset) * counts_per_meter."""

from dataclasses import dataclass

from crossstrip_ros.validation import finite, require

INT32_MIN, INT32_MAX = -2 ** 31, 2 ** 31 - 1


@dataclass(frozen=True)
class JointScaling:
    """The linear map between one joint (m) and its drive's position counts."""

    counts_per_meter: float
    offset: float = 0.0

    def __post_init__(self):
        require(finite('counts_per_meter', self.counts_per_meter) != 0.0,
                f'counts_per_meter must be finite and non-zero, got {self.counts_per_meter!r}')
        finite('offset', self.offset)

    def to_counts(self, position):
        """Return the drive position (counts, rounded to the nearest count) for a joint value."""
        counts = round((position - self.offset) * self.counts_per_meter)
        if not INT32_MIN <= counts <= INT32_MAX:
            raise ValueError(f'{position!r} m is {counts} counts, outside the 32-bit range')
        return counts

    def to_meters(self, counts):
        """Return the joint value (m) of a drive position in counts."""
        return counts / self.counts_per_meter + self.offset

    def speed_to_counts(self, speed):
        """Return a speed or acceleration (m/s, m/s^2) in counts per second (squared)."""
        return abs(round(speed * self.counts_per_meter))

    def limits_to_counts(self, limits):
        """Return (min, max) counts for joint limits (min, max), whatever the sign of the scale."""
        a, b = self.to_counts(limits[0]), self.to_counts(limits[1])
        return min(a, b), max(a, b)
