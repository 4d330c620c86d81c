"""
Grids of joint configurations, and measuring the tip at each (the calibration's procedure).

A pose is reached either as a tip goal through the trajectory node (:func:`measure_goal_poses`:
its path, dither and settling, exactly as the goals the calibration is for are executed), or
by joint commands that do the same steps (:func:`measure_poses`: move, hysteresis dither, set
point; optionally approached from one side first). Its tip is the mean of ``samples`` tracker
frames. The rows then go to the measurement CSV of ``model_report`` (``q1, q2, s, x, y, z``;
s = L for the tip of a tip-only tracker).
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


def random_configurations(count, q1_limits=(-0.004, 0.004), q2_limits=(0.020, 0.050), seed=0,
                          margin=0.05):
    """Return ``count`` (q1, q2) drawn uniformly inside the limits, ``margin`` of each in."""
    rng = np.random.default_rng(seed)
    inside = [(low + margin * (high - low), high - margin * (high - low))
              for low, high in (q1_limits, q2_limits)]
    return [(float(rng.uniform(*inside[0])), float(rng.uniform(*inside[1])))
            for _ in range(int(count))]


# A configuration counts as measured (calibrate --resume) when a pose of the CSV lies this
# close to it in both joints (m): a goal ends within the driver's position tolerance of it.
MEASURED_MATCH = 2e-4


def still_to_measure(poses, measured, match=MEASURED_MATCH):
    """Return the (q1, q2) of ``poses`` that no (q1, q2) of ``measured`` lies ``match`` near."""
    return [(q1, q2) for q1, q2 in poses
            if not any(abs(q1 - m1) <= match and abs(q2 - m2) <= match for m1, m2 in measured)]


def dithered_from_below(poses, q1_limits=(-0.004, 0.004), amplitude=0.001):
    """
    Return the configurations the dither ends pushing q1 in by its whole ``amplitude``.

    The dither ends every goal with the move q1 - A -> q1, which leaves the friction at the
    disc on the same side after every goal: the bias a calibration fits. Below q1_low + A the
    excursion is clipped at the limit, the last move is short or downward, and the strip ends
    on the other side of the friction: such poses would teach the fit a bias the goals in the
    rest of the workspace do not have.
    """
    return [(q1, q2) for q1, q2 in poses if q1 >= q1_limits[0] + amplitude - 1e-12]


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


# A pose reached this far (m, either joint) from its grid configuration is said: the goal's
# IK took another branch (or the trajectory node's model is another than calibrate's).
OFF_GRID = 1e-4
# The profile a start is judged with: a straight path's joints do not depend on its timing.
_PLAN_PROFILE = ((0.02, 0.02), (0.2, 0.2))


def _same(a, b, tolerance=1e-6):
    return abs(a[0] - b[0]) <= tolerance and abs(a[1] - b[1]) <= tolerance


def branch_start(model, q1, q2, q1_limits=(-0.004, 0.004), q2_limits=(0.020, 0.050)):
    """
    Return joints from which the tip goal of (q1, q2) ends at (q1, q2), as the node plans it.

    A tip has up to two configurations in the limits ((-2, 20) mm and (+2.312, 25.357) mm
    share one), and every q2 solves the straight robot's: the trajectory node takes the
    solution nearest to where the slides stand and follows a straight tip path from there.
    Tried in turn: the straight robot at the pose's q2 (the goal then bends the strip in, as
    the goals it calibrates do), half way in, and the pose itself (no path: the dither only).
    The first whose nearest solution and straight path (``plan_straight``, or its joint-move
    fallback) end at (q1, q2) is returned.
    """
    from crossstrip_ros.trajectory.tip_path import plan_straight

    x, z = (float(v) for v in model.tip(q1, q2))
    for start_q1 in (0.0, 0.5 * q1):
        start = (min(max(start_q1, q1_limits[0]), q1_limits[1]), q2)
        solution = model.inverse(x, z, q1_limits, q2_limits, current=start)
        if not solution.reachable or not _same((solution.q1, solution.q2), (q1, q2)):
            continue
        path = plan_straight(model, start, (x, z), q1_limits, q2_limits, *_PLAN_PROFILE)
        if path.reason or _same(path.joints[-1], (q1, q2)):
            return start
    return (q1, q2)


class SkippedPose(Exception):
    """A configuration whose goal the trajectory node rejected as unreachable (not an error)."""


# How many times a pose is tried again after its goal ended for a reason that passes (a pause
# that timed out on a busy machine, a preemption, a driver recovering) before it is skipped.
RETRIES = 2
# Ends that a second try cannot mend: said and the run stops (canceled: someone meant it).
FINAL = ('canceled',)


def measure_goal_poses(joint_client, goal_client, poses, model, samples=30, timeout=30.0,
                       on_skip=None, on_retry=None, retries=RETRIES, limits=None,
                       on_off_grid=None):
    """
    Reach each (q1, q2) as a tip goal of the trajectory node; yield a Pose for each.

    The goal is ``model``'s tip of the configuration; the trajectory node solves it with its
    own model, so the pose's joints are the measured ones after the goal (what the fit
    needs). With ``limits`` ((q1 low, high), (q2 low, high)) the slides are first moved by
    joint commands to the pose's :func:`branch_start`, so the goal ends on the grid's branch;
    one that still ends more than OFF_GRID away is said (``on_off_grid(q1, q2, joints)``) and
    kept: it is a measured pose all the same. A goal rejected as outside the workspace is
    skipped (``on_skip(q1, q2, reason)``). A goal that ended otherwise (aborted, preempted,
    rejected while the driver was not ready) is tried again once the driver is ready, up to
    ``retries`` times (``on_retry(q1, q2, attempt, why)``), then skipped with why: the run
    goes on and is fitted from the poses it has. RuntimeError for a goal with no outcome (no
    trajectory node answers), a driver not ready again within ``timeout``, a canceled goal,
    or a trajectory node in closed loop (its corrections would end the goals differently
    from the open loop being calibrated).
    """
    from crossstrip_ros.clients.goal_client import status_values

    for q1, q2 in poses:
        began = time.monotonic()
        x, z = (float(v) for v in model.tip(q1, q2))
        where = f'q1 {q1 * 1e3:.3f} mm, q2 {q2 * 1e3:.3f} mm'
        start = None if limits is None else branch_start(model, q1, q2, *limits)
        for attempt in range(1 + retries):
            if start is not None:
                joint_client.move(*start, timeout)
            goal_id = goal_client.send(x, z)
            end = goal_client.wait(goal_id, timeout)
            if end is None:
                raise RuntimeError(f'the goal for {where} had no outcome within {timeout:g} '
                                   's: is crossstrip_trajectory running?')
            values = status_values(end)
            if 'iterations' in values:
                raise RuntimeError('the trajectory node runs in closed loop: calibrate '
                                   'measures the open loop (set its closed_loop false for the '
                                   'run)')
            why = f"{end.message}: {values.get('reason', '')}"
            if end.message == 'succeeded' or (
                    end.message == 'rejected' and 'outside the workspace' in why):
                break
            if end.message in FINAL:
                raise RuntimeError(f'the goal for {where} {why}')
            if attempt < retries:
                if on_retry is not None:
                    on_retry(q1, q2, attempt + 1, why)
                joint_client.wait_ready(timeout)
        if end.message != 'succeeded':
            if on_skip is not None:
                on_skip(q1, q2, values['reason'] if end.message == 'rejected' and
                        'outside the workspace' in why else
                        f"{1 + retries} {'try' if retries == 0 else 'tries'}, the last {why}")
            continue
        joints = joint_client.joints
        if on_off_grid is not None and not _same(joints, (q1, q2), OFF_GRID):
            on_off_grid(q1, q2, tuple(joints[:2]))
        tip, spread = joint_client.measure(samples, timeout)
        yield Pose(float(joints[0]), float(joints[1]), tuple(joints[:2]), tip, spread,
                   time.monotonic() - began)
