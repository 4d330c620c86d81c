"""
Straight-line tip moves: the segment from the tip to the goal as a timed joint path.

The segment is sampled every ``STEP`` of tip travel, each sample solved by the inverse
kinematics from the one before (so the joints stay on one continuous branch), and the joint
path is timed as fast as each joint's velocity and acceleration allow: the tip moves along the
segment with a speed profile found by a forward and a backward pass over the samples (the
speed at each sample bounded by every joint's velocity limit, the change of speed between
samples by every joint's acceleration limit). The driver plays the points linearly in between,
as it plays any joint_trajectory.

Also the joint-space move's time (each slide on its own trapezoid), to compare against.
"""

from dataclasses import dataclass
import math

import numpy as np

STEP = 2e-4             # m of tip travel between samples
JOINT_STEP = 2.5e-4     # m: the largest joint step between points (steeper: the step halves)
SMALLEST_STEP = 1e-6    # m of tip travel: a joint jump still there is a change of branch
STRAIGHT_Q1 = 1e-6      # m: q1 this close to 0 is the straight robot (q2 moves no tip)
PROBE = 1e-5            # m along the segment where a straight start's branches are found
VELOCITY_MARGIN = 0.95  # of each joint's velocity limit: the driver refuses a faster segment
NO_MOTION = 1e-9        # m: set-points closer than this differ by rounding only


@dataclass(frozen=True)
class TipPath:
    """A timed joint path; ``reason`` says why there is none (then the arrays are empty)."""

    times: np.ndarray            # s from the start, one per point
    joints: np.ndarray           # (n, 2): q1, q2 (m)
    reason: str = ''

    @property
    def duration(self):
        """Return the time the path takes (s)."""
        return float(self.times[-1]) if len(self.times) else 0.0


def _refused(reason):
    return TipPath(np.zeros(0), np.zeros((0, 2)), reason)


def plan_straight(model, start, goal, q1_limits, q2_limits, velocity, acceleration):
    """
    Plan the straight tip move from the joints ``start`` to the tip point ``goal`` (x, z).

    ``velocity`` and ``acceleration`` are per joint (m/s, m/s^2). Returns a TipPath whose first
    point is ``start`` at time 0 and whose last is the IK solution of ``goal``; where the
    segment leaves the workspace or the limits, or no continuous branch follows it, a TipPath
    with the reason.
    """
    q_start = np.array(start, dtype=float)
    tip_start = np.array(model.tip(*q_start), dtype=float)
    tip_goal = np.array(goal, dtype=float)
    length = float(np.hypot(*(tip_goal - tip_start)))
    refusal = ''
    for first in _starts(model, q_start, tip_start, tip_goal, length, q1_limits, q2_limits):
        joints = [q_start] + ([first] if first is not None else [])
        refusal = _along(model, joints, tip_start, tip_goal, length, q1_limits, q2_limits)
        if not refusal:
            joints = np.array(joints)
            return TipPath(_timed(joints, np.asarray(velocity, float),
                                  np.asarray(acceleration, float)), joints)
    return _refused(refusal)


def _starts(model, q_start, tip_start, tip_goal, length, q1_limits, q2_limits):
    """
    Yield where the joints go before the tip moves: nowhere, or (straight) a q2 to take up.

    Straight (q1 = 0) the tip does not depend on q2, and the segment can leave on either of
    two branches, each with a q2 of its own: q2 moves there first (the tip stays still), then
    the branch is followed. Each branch is tried.
    """
    if abs(q_start[0]) > STRAIGHT_Q1 or length <= 0.0:
        yield None
        return
    probe = tip_start + min(PROBE, length) / length * (tip_goal - tip_start)
    solutions = model.inverse(*probe, q1_limits, q2_limits, current=tuple(q_start)).solutions
    for _, q2 in solutions or [(None, None)]:
        yield None if q2 is None else np.array((q_start[0], q2))


def _along(model, joints, tip_start, tip_goal, length, q1_limits, q2_limits):
    """Follow the segment from ``joints[-1]``, appending the joints; return a refusal or ''."""
    count = max(int(math.ceil(length / STEP)), 1) + 1
    previous = 0.0
    for fraction in np.linspace(0.0, 1.0, count)[1:]:
        refusal = _follow(model, joints, tip_start, tip_goal, previous, fraction, length,
                          q1_limits, q2_limits)
        if refusal:
            return refusal
        previous = fraction
    return ''


def _follow(model, joints, tip_start, tip_goal, low, high, length, q1_limits, q2_limits):
    """
    Append the joints from fraction ``low`` to ``high`` of the segment; return a refusal or ''.

    A step the joints take in a jump is halved until it is smooth (where the tip is slow to
    follow one joint, the joints move far per step); a jump that stays as the step shrinks
    to SMALLEST_STEP is a change of branch: the one followed ended at a joint limit.
    """
    x, z = tip_start + high * (tip_goal - tip_start)
    solution = model.follow(x, z, q1_limits, q2_limits, tuple(joints[-1]))
    if not solution.reachable:
        return (f'the straight line leaves the workspace within the joint limits at '
                f'(x={x:.6g}, z={z:.6g}) m, {high * length * 1e3:.1f} mm from the start')
    point = np.array((solution.q1, solution.q2))
    if np.max(np.abs(point - joints[-1])) <= JOINT_STEP:
        joints.append(point)
        return ''
    if (high - low) * length <= SMALLEST_STEP:
        return (f'the straight line leaves the joint limits on the inverse-kinematics '
                f'branch it starts on at (x={x:.6g}, z={z:.6g}) m, '
                f'{high * length * 1e3:.1f} mm from the start')
    middle = 0.5 * (low + high)
    return _follow(model, joints, tip_start, tip_goal, low, middle, length, q1_limits,
                   q2_limits) or _follow(model, joints, tip_start, tip_goal, middle, high,
                                         length, q1_limits, q2_limits)


def _timed(joints, velocity, acceleration):
    """Return the times of the points: the fastest speed profile within the limits."""
    steps = np.diff(joints, axis=0)                      # (n - 1, 2)
    travel = np.max(np.abs(steps) / velocity, axis=1)    # s per step at full speed, any joint
    if not np.any(travel > 0.0):
        return np.zeros(len(joints))
    # The path parameter is "joint time": u advances by 1 per second when the limiting joint
    # runs at its velocity limit. Each step's length in u is `travel`; speed du/dt <= 1.
    # Acceleration: d2q/dt2 = dq/du * d2u/dt2 + d2q/du2 * (du/dt)^2. The first term bounds
    # the change of speed between points, the second the speed where the joints turn.
    du = np.maximum(travel, 1e-12)
    slopes = steps / du[:, None]                         # dq/du per step (|.| <= velocity)
    with np.errstate(divide='ignore'):
        change = np.min(acceleration / np.maximum(np.abs(slopes), 1e-30), axis=1)
        bend = np.abs(np.diff(slopes, axis=0)) / (0.5 * (du[:-1] + du[1:]))[:, None]
        turn = np.min(np.sqrt(acceleration / np.maximum(bend, 1e-30)), axis=1)
    cap = np.full(len(joints), VELOCITY_MARGIN)
    cap[1:-1] = np.minimum(cap[1:-1], turn)
    cap[0] = cap[-1] = 0.0
    for _ in range(8):
        times = _passes(cap, change, du)
        # Both terms together may still exceed a limit somewhere: slow down there, again.
        excess = _acceleration(joints, times) / acceleration
        worst = np.max(excess, axis=1)
        if not worst.size or worst.max() <= 1.0 + 1e-6:
            break
        over = worst > 1.0
        cap[1:-1][over] = np.minimum(cap[1:-1][over], _speeds(cap, change, du)[1:-1][over] /
                                     np.sqrt(worst[over]) * 0.98)
    return times


def _speeds(cap, change, du):
    """Return the speed at each point: within the caps, changing within the limits."""
    speed = cap.copy()
    for i in range(1, len(speed)):                       # forward: speed up within the limit
        speed[i] = min(speed[i], math.sqrt(speed[i - 1] ** 2 + 2.0 * change[i - 1] * du[i - 1]))
    for i in range(len(speed) - 2, -1, -1):              # backward: slow down within it
        speed[i] = min(speed[i], math.sqrt(speed[i + 1] ** 2 + 2.0 * change[i] * du[i]))
    return speed


def _passes(cap, change, du):
    speed = _speeds(cap, change, du)
    # Each step at the mean of its end speeds (constant acceleration over the step).
    mean = 0.5 * (speed[:-1] + speed[1:])
    dt = np.where(mean > 0.0, du / np.maximum(mean, 1e-12),
                  np.sqrt(2.0 * du / np.maximum(change, 1e-12)))
    return np.concatenate(([0.0], np.cumsum(dt)))


def _acceleration(joints, times):
    """Return |d2q/dt2| at each inner point of a piecewise-linear timed path, (n - 2, 2)."""
    velocity = np.diff(joints, axis=0) / np.maximum(np.diff(times), 1e-12)[:, None]
    middles = 0.5 * (times[1:] + times[:-1])
    return np.abs(np.diff(velocity, axis=0)) / np.maximum(np.diff(middles), 1e-12)[:, None]


def joint_line(start, end, velocity, acceleration, points=11):
    """
    Return the timed path that moves both joints together along the line from start to end.

    Where the tip must not sweep between two set-points (a bounded dither moving q2 with q1),
    the joints arrive together instead of each on its own profile. Joints that differ by
    rounding only (less than ``NO_MOTION``) make no line: the start alone, duration 0 (timed,
    its points would all fall on one nanosecond, which the driver refuses).
    """
    if np.max(np.abs(np.subtract(end, start))) < NO_MOTION:
        return TipPath(np.zeros(1), np.array([start], float))
    joints = np.array(start, float) + np.multiply.outer(np.linspace(0.0, 1.0, points),
                                                        np.subtract(end, start))
    return TipPath(_timed(joints, np.asarray(velocity, float), np.asarray(acceleration, float)),
                   joints)


def joint_move_time(start, end, velocity, acceleration):
    """Return the time of the joint-space move: each joint on its trapezoid, the slower one."""
    times = []
    for distance, v, a in zip(np.abs(np.subtract(end, start)), velocity, acceleration):
        if distance * a >= v * v:                        # reaches the profile velocity
            times.append(distance / v + v / a)
        else:
            times.append(2.0 * math.sqrt(distance / a))
    return max(times)


def deviation(model, joints, start_tip, goal):
    """Return the largest distance of the model tip of ``joints`` from the segment (m)."""
    tips = np.array(model.tip(joints[:, 0], joints[:, 1]))
    a, b = np.asarray(start_tip, float), np.asarray(goal, float)
    direction = b - a
    span = float(direction @ direction)
    along = np.clip(((tips - a) @ direction) / span, 0.0, 1.0) if span > 0 else 0.0
    nearest = a + np.multiply.outer(along, direction)
    return float(np.max(np.hypot(*(tips - nearest).T)))
