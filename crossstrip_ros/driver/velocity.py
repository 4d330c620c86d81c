"""A slide's velocity from its position frames, over a span of bus time long enough to trust."""

from collections import deque

# Frames reach the master bunched or spread out (a gateway or hub that stalls, a busy host):
# two frames 5 ms apart by their stamps may carry the same position, or positions sampled
# 0.1 ms apart may be stamped 5 ms apart. Over four TPDO periods that error is a fraction.
VELOCITY_SPAN = 0.02      # s of bus time the estimate spans at least, once frames cover it


class VelocityEstimate:
    """
    Velocity from the newest position frame and the newest one at least ``span`` before it.

    A gap in the frames (a late drive, a stalled bus) makes the span longer, never shorter:
    the estimate is then the mean velocity over the gap, not a stop.
    """

    def __init__(self, span=VELOCITY_SPAN):
        self.span = span
        self._frames = deque()        # (bus time, position): one reference, then newer ones

    def add(self, when, position):
        """Take a frame's bus time (s) and position (any unit)."""
        frames = self._frames
        frames.append((when, position))
        while len(frames) > 2 and frames[1][0] <= when - self.span:
            frames.popleft()

    def velocity(self):
        """Return the position's rate (unit/s); 0.0 before two frames with distinct times."""
        if len(self._frames) < 2:
            return 0.0
        (start, first), (end, last) = self._frames[0], self._frames[-1]
        return (last - first) / (end - start) if end > start else 0.0
