"""
How a goal's joints move: the straight tip path or the joint move, and the dither's steps.

:class:`Moves` is a part of :class:`GoalExecutor`.
"""

from crossstrip_ros.trajectory.dither import bounded_excursion, plan_dither
from crossstrip_ros.trajectory.tip_path import joint_line, plan_straight, TipPath
import numpy as np

# A bounded dither is planned to this share of dither_max_sweep: the drives trail the joint
# line (measured on slide_sim: up to 19 % beyond the planned sweep, 0.02 m/s, 0.5 m/s^2).
SWEEP_PLANNED = 0.8
# ... and its joint lines run at this share of the profile velocity: the tip's sweep is as
# sensitive to q2 trailing q1 as the q2 motion is large, and a drive trails by v^2 / (2 d).
DITHER_LINE_SPEED = 0.25


def sent(path):
    """
    Return a timed path as the driver is sent it: its start a point at time 0.

    The driver plays a trajectory from where its joints are on receipt and checks the first
    segment's speed from there; joints still moving (a goal that preempts a servo stream or
    another goal) would be farther on than where the path was planned from, and a first
    segment near the profile velocity refused. A point at time 0 is a plain set-point: the
    path starts from where it was planned from, and every segment is the planned one.
    """
    return TipPath(path.times - path.times[0], path.joints)


class Moves:
    """The moves of the goal executor (a part of GoalExecutor)."""

    _driver_profile = None          # (velocities, accelerations) the driver said it runs

    def use_driver_profile(self, velocity, acceleration):
        """
        Time the moves by the driver's own profile (each a pair of m/s, m/s^2 per axis).

        The driver refuses a trajectory faster than its profile whole: the profile it says
        on driver_state wins over this node's profile_velocity and profile_acceleration.
        """
        self._driver_profile = (tuple(float(v) for v in velocity),
                                tuple(float(a) for a in acceleration))

    def profile(self):
        """Return the (velocities, accelerations) the moves are timed by."""
        if self._driver_profile is not None:
            return self._driver_profile
        return tuple(self.settings.profile_velocity), tuple(self.settings.profile_acceleration)

    def _straight(self, goal, start, solution):
        """Plan the straight tip move from the measured joints to the IK solution's tip."""
        settings = self.settings
        target = tuple(float(v) for v in self.model.tip(*solution))   # the goal, or nearest
        velocity, acceleration = self.profile()
        try:
            return plan_straight(self.model, start, target, settings.q1_limits,
                                 settings.q2_limits, velocity, acceleration)
        except Exception as error:      # noqa: B902 - a goal must end, whatever went wrong
            return TipPath(np.zeros(0), np.zeros((0, 2)),
                           f'planning failed: {type(error).__name__}: {error}')

    def _dithered_set_points(self, q1, q2):
        """Return the goal's set-points (the solution, the dither, the solution) and amplitudes."""
        settings = self.settings
        if not settings.dither_enabled or settings.dither_cycles <= 0:
            return [(q1, q2)], (0.0, 0.0)
        amplitudes = (settings.dither_amplitude, 0.0)
        if settings.dither_max_sweep > 0.0:
            amplitudes = self._bounded_excursion(q1, q2)
        plan = plan_dither(q1, q2, amplitudes[0], settings.dither_cycles, settings.q1_limits,
                           q2_amplitude=amplitudes[1], q2_limits=settings.q2_limits)
        return [(q1, q2)] + [(float(a), float(b)) for a, b in plan], \
            tuple(float(a) for a in amplitudes)

    def _bounded_excursion(self, q1, q2):
        """Return the (q1, q2) amplitudes of the bounded dither at (q1, q2)."""
        settings = self.settings
        return tuple(float(a) for a in bounded_excursion(
            self.model, q1, q2, settings.dither_amplitude,
            SWEEP_PLANNED * settings.dither_max_sweep, settings.q1_limits,
            settings.q2_limits)[:2])

    def _joint_line(self, start, end):
        """
        Return the command that moves both joints together from ``start`` to ``end``.

        A bounded dither moves q2 with q1, and a correction's approach keeps within the bound:
        both joints go together, so the tip keeps within the bound between the set-points too
        (not each slide on its own profile). An excursion clipped onto the last is no motion:
        the set-point itself.
        """
        velocity, acceleration = self.profile()
        line = joint_line(start, end, [DITHER_LINE_SPEED * v for v in velocity], acceleration)
        return sent(line) if line.duration > 0.0 else tuple(end)

    def _dither_step(self, active):
        """Return the command of the active goal's set-point ``index``: a point or a line."""
        target = active.set_points[active.index]
        lines = self.settings.dither_max_sweep > 0.0 if active.iterations else active.dither[1]
        if lines:
            return self._joint_line(active.set_points[active.index - 1], target)
        return target
