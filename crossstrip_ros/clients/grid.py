"""
Grids of joint configurations, and measuring the tip at each (the calibration's procedure).

A pose is reached as a tip goal reaches it (move, hysteresis dither, set point; optionally
approached from one side first) and its tip is the mean of ``samples`` tracker frames. The
rows then go to the measurement CSV of ``model_report`` (``q1, q2, s, x, y, z``; s = L for
the tip of a tip-only tracker).
"""

from dataclasses import dataclass, field
import re
import time

import numpy as np

PAPER_Q2 = np.arange(20, 51, 5) * 1e-3
PAPER_Q1 = np.array([-4, -2, 0, 2, 4]) * 1e-3


def configurations(q1_values, q2_values):
    """Return [(q1, q2)] in the paper's order: q2 outer (the crossover), q1 inner."""
    return [(float(q1), float(q2)) for q2 in q2_values for q1 in q1_values]


def parse_grid(text, q1_limits=(-0.004, 0.004), q2_limits=(0.020, 0.050)):
    """
    Return the configurations of ``paper`` or ``N1xN2`` (N1 values of q1, N2 of q2).

    ``N1xN2`` spans the joint limits evenly, ends included; raises ValueError for anything
    else, saying what is accepted.
    """
    if text == 'paper':
        return configurations(PAPER_Q1, PAPER_Q2)
    match = re.fullmatch(r'(\d+)x(\d+)', text)
    if not match or min(int(match[1]), int(match[2])) < 1:
        raise ValueError(f"grid {text!r}: expected 'paper' or N1xN2 (N1 values of q1 times N2 "
                         'of q2 across the joint limits, e.g. 5x7)')
    count1, count2 = int(match[1]), int(match[2])

    def values(limits, count):
        return np.array([0.5 * (limits[0] + limits[1])]) if count == 1 \
            else np.linspace(limits[0], limits[1], count)

    return configurations(values(q1_limits, count1), values(q2_limits, count2))


@dataclass
class Pose:
    """One measured pose: commanded joints, measured joints, tracked tip (m), time (s)."""

    q1: float
    q2: float
    joints: tuple
    tip: np.ndarray
    spread: np.ndarray
    seconds: float
    marks: np.ndarray = field(default_factory=lambda: np.empty((0, 4)))   # (s, x, y, z)

    def rows(self, length):
        """Return the pose's CSV rows: the marks, then the tip at s = ``length``."""
        rows = [(self.q1, self.q2, *mark) for mark in self.marks]
        rows.append((self.q1, self.q2, length, *self.tip))
        return rows


def measure_poses(client, poses, samples=30, dither=(0.001, 5), approach=None,
                  q1_limits=(-0.004, 0.004), timeout=30.0):
    """
    Reach and measure each (q1, q2) in turn; yield a Pose for each.

    ``client`` is a :class:`~crossstrip_ros.clients.joints.JointClient` whose node spins
    elsewhere. Raises what the client raises (RuntimeError for a move, TrackerError
    for the tracker) at the pose where it happened; the poses yielded before stand.
    """
    for q1, q2 in poses:
        start = time.monotonic()
        client.reach(q1, q2, dither=dither, q1_limits=q1_limits, approach=approach,
                     timeout=timeout)
        joints = client.joints
        tip, spread = client.measure(samples, timeout)
        yield Pose(q1, q2, tuple(joints[:2]), tip, spread, time.monotonic() - start)
