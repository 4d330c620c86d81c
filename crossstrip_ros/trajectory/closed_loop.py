"""
Closing the loop on the tracker: averaging ``tip_measured``, rejecting outliers, retargeting.

The correction retargets the inverse kinematics rather than stepping with a Jacobian: after
measuring the tip m_k at the joints q_k, the next virtual goal is g_{k+1} = f(q_k) + (g - m_k)
-- where the model puts the tip, plus what the tracker says is missing -- and the model's IK
solves it. Near the solution this is the Newton
step with the model's Jacobian (so it converges as fast as the model's Jacobian is right: a
few per cent off on a plant with friction and length change, a contraction of ~0.1 per
iteration), but it keeps what the closed-form IK gives: no singular Jacobian at the straight
configuration (where the tip does not move with q2), the joint limits and the solution nearest
the current joints. A virtual goal outside the model's workspace (near its edges, which the
plant's may not share) gets a damped least-squares step of the model's Jacobian instead,
clipped to the joint limits; one clipped there without progress ends the goal.

Every correction is approached from below (q - A, then q; A the dither amplitude), the
direction the dither ends with: the friction's play (in how the strip is shared, and in the
disc's drag) then sits on the same branch as after the dither, so a correction that reverses a
joint does not stall in the dead band or flip between branches (measured: a correction made
straight, without it, oscillates by the disc drag's play in q2 and fails to converge on some
plants; ``bench/bench_closed_loop.py`` compares).
"""

import math

import numpy as np


class TipAverager:
    """
    Average tracker frames taken after a moment, rejecting outliers.

    Parameters
    ----------
    samples : int
        Inliers to average.
    outlier : float
        A frame farther than this (m, 3-D) from the median of the frames so far is an
        outlier: dropped and counted (a jump far outside the tracker's noise -- a reflection,
        a marker swap -- must not move the robot).

    """

    def __init__(self, samples, outlier):
        self.samples = int(samples)
        self.outlier = float(outlier)
        self.since = None
        self.frames = []
        self.outliers = 0

    def start(self, since):
        """Count frames taken at or after ``since`` (s, the caller's clock) from now on."""
        self.since, self.frames = since, []

    def add(self, taken, point):
        """Take one frame (its acquisition time, (x, y, z)); return True when it counted."""
        if self.since is None or taken < self.since:
            return False
        self.frames.append(np.asarray(point, dtype=float))
        return True

    def mean(self):
        """Return the mean of the inliers once there are ``samples`` of them, else None."""
        if len(self.frames) < self.samples:
            return None
        frames = np.array(self.frames)
        median = np.median(frames, axis=0)
        inliers = np.linalg.norm(frames - median, axis=1) <= self.outlier
        if inliers.sum() < self.samples:
            # Drop the outliers for good, and wait for more frames.
            self.outliers += int((~inliers).sum())
            self.frames = list(frames[inliers])
            return None
        return frames[inliers][:self.samples].mean(axis=0)


def in_plane_error(goal, point):
    """Return the in-plane distance (m) from the goal (x, z) to a point (x, y, z)."""
    return math.hypot(point[0] - goal[0], point[2] - goal[1])


def retarget(model_tip, goal, measured):
    """Return the next virtual goal: f(q_k) + (g - m_k), in the plane (x, z)."""
    return (model_tip[0] + goal[0] - measured[0], model_tip[1] + goal[1] - measured[2])


# The largest correction of one iteration (q1, q2) (m): a trust region, as the model's
# Jacobian is good near the pose only (and the q2 column vanishes toward straight).
CORRECTION_STEP = (0.001, 0.005)


def limit_step(start, target, largest=CORRECTION_STEP):
    """Return ``target`` moved back toward ``start`` so no joint moves more than ``largest``."""
    step = np.subtract(target, start)
    scale = min([1.0] + [limit / abs(d) for d, limit in zip(step, largest) if d != 0.0])
    return tuple(float(v) for v in np.add(start, scale * step))


def jacobian_step(model, q1, q2, goal, measured, q_limits, damping=0.05):
    """
    Return joints corrected by a bounded least-squares step of the model's Jacobian.

    The fallback when the retargeted goal leaves the model's workspace (near its edges the
    plant may reach what the model cannot): the step dq minimising |J dq - (g - m)|^2 +
    damping^2 |dq|^2 with q + dq within the joint limits -- the unconstrained step, or, if
    that leaves the limits, the best step with the offending joints held at their limits.
    Returns (q1, q2, clipped).
    """
    jacobian = np.asarray(model.tip_jacobian(q1, q2), dtype=float)
    error = np.array([goal[0] - measured[0], goal[1] - measured[2]])
    q = np.array([q1, q2])
    low = np.array([q_limits[0][0], q_limits[1][0]])
    high = np.array([q_limits[0][1], q_limits[1][1]])

    def solve(free, residual):
        columns = jacobian[:, free]
        step = np.zeros(2)
        step[free] = np.linalg.solve(columns.T @ columns + damping ** 2 * np.eye(free.sum()),
                                     columns.T @ residual)
        return step

    step = solve(np.array([True, True]), error)
    outside = (q + step < low) | (q + step > high)
    if not outside.any():
        return float(q1 + step[0]), float(q2 + step[1]), False
    # Hold the joints that left at their limits; the others take what is left of the error.
    held = (np.clip(q + step, low, high) - q) * outside
    if not outside.all():
        held = held + solve(~outside, error - jacobian @ held)
    target = np.clip(q + held, low, high)
    return float(target[0]), float(target[1]), True


def approach_from_below(q1, q2, amplitude, q1_limits, q2_limits, q2_amplitude=None):
    """
    Return the set-points of a correction: from (q1 - A, q2 - A2) (within the limits) to (q1, q2).

    A2 is A unless given. Both joints arrive from the same side at every iteration, whatever
    the correction's direction (by default moving up): the play in the strip's share (q1) and
    in the disc's drag (q2) then sits on the same branch each time. A bounded dither gives its
    own excursion (A, A2), so that the approach keeps the tip within its bound too.
    """
    q2_amplitude = amplitude if q2_amplitude is None else q2_amplitude
    below = (max(q1 - amplitude, q1_limits[0]),
             min(max(q2 - q2_amplitude, q2_limits[0]), q2_limits[1]))
    points = [below] if below != (q1, q2) else []
    return points + [(q1, q2)]
