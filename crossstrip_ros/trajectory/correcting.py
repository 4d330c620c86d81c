"""
The closed loop of a goal: measure the tip once it has arrived, correct toward the goal.

Each correction is approached from below (both joints arrive moving up: the friction's bias
repeats); the loop gives up at the joint limits or after its corrections, at the best pose it
measured. :class:`Correcting` is a part of :class:`GoalExecutor`.
"""

import math

from crossstrip_ros.trajectory.closed_loop import approach_from_below, CORRECTION_STEP, \
    in_plane_error, jacobian_step, limit_step, retarget
from crossstrip_ros.trajectory.goals import ABORTED, EXECUTING, SUCCEEDED


class Correcting:
    """The closed loop of the goal executor (a part of GoalExecutor)."""

    def _tracker_fresh(self, now):
        seen = self._tracker_seen
        return seen is not None and now - seen <= self.settings.closed_loop_timeout

    def _arrived(self, now):
        """All set-points reached: measure the tip if there is a tracker, else succeed."""
        active = self._active
        if active.giving_up:
            return [self._end(ABORTED, active.giving_up)], None
        if not (self.settings.closed_loop or self._tracker_fresh(now)):
            return [self._end(SUCCEEDED, active.note)], None
        active.measuring, active.measure_started = True, now
        self._averager.start(now)
        return [self._status(active.goal, EXECUTING, active.note)], None

    def _measured(self, tip, now):
        active, settings = self._active, self.settings
        active.measuring, active.measured = False, tip
        goal = (active.goal.x, active.goal.z)
        error = in_plane_error(goal, tip)
        improved = active.best is None or error < active.best[0]
        if improved:
            active.best = (error, active.iterations, active.q1, active.q2, tip)
        if not settings.closed_loop or error <= settings.closed_loop_tolerance:
            return [self._end(SUCCEEDED, active.note)], None
        if active.iterations >= settings.closed_loop_iterations:
            return self._give_up(f'no convergence within {active.iterations} corrections')
        if active.at_limit and not improved:
            return self._give_up(active.at_limit)
        # Where the model says the tip is, plus what the tracker says is missing.
        active.virtual = retarget(tuple(self.model.tip(active.q1, active.q2)), goal, tip)
        limits = (settings.q1_limits, settings.q2_limits)
        try:
            result = self.model.inverse(*active.virtual, *limits, current=(active.q1, active.q2))
            if result.reachable:
                q1, q2, clipped = result.q1, result.q2, False
            else:
                # Outside the model's workspace (whose edge is not the plant's): a Jacobian
                # step from here instead, bounded by the joint limits.
                q1, q2, clipped = jacobian_step(self.model, active.q1, active.q2, goal, tip,
                                                limits)
        except ValueError as failure:
            return self._give_up(f'correction failed: {failure}')
        q1, q2 = limit_step((active.q1, active.q2), (q1, q2), CORRECTION_STEP)
        active.at_limit = (f'the correction leaves the joint limits (q1 '
                           f'{list(settings.q1_limits)}, q2 {list(settings.q2_limits)} m)'
                           if clipped else '')
        if math.hypot(q1 - active.q1, q2 - active.q2) <= settings.position_tolerance:
            return self._give_up(active.at_limit or 'no correction possible')
        active.iterations += 1
        return [self._status(active.goal, EXECUTING, active.note)], self._go_to(q1, q2)

    def _go_to(self, q1, q2):
        """
        Make (q1, q2), approached from below, the active goal's set-points; return the first.

        With ``dither_max_sweep`` the approach is the bounded dither's excursion at (q1, q2),
        and the joints go there and on together (joint lines): the tip keeps within the bound
        through the corrections as through the dither.
        """
        active, settings = self._active, self.settings
        came_from = (active.q1, active.q2)
        active.q1, active.q2 = q1, q2
        if settings.dither_max_sweep > 0.0:
            a1, a2 = self._bounded_excursion(q1, q2)
            active.set_points = approach_from_below(q1, q2, a1, settings.q1_limits,
                                                    settings.q2_limits, q2_amplitude=a2)
        else:
            active.set_points = approach_from_below(q1, q2, settings.dither_amplitude,
                                                    settings.q1_limits, settings.q2_limits)
        active.index = 0
        if settings.dither_max_sweep > 0.0:
            return self._joint_line(came_from, active.set_points[0])
        return active.set_points[0]

    def _give_up(self, why):
        """Abort the goal at its best pose: go back there first if the robot is elsewhere."""
        active, settings = self._active, self.settings
        error, iteration, q1, q2, tip = active.best
        reason = (f'{why}; stopped at the best pose: measured error {error * 1e3:.3f} mm '
                  f'(iteration {iteration}), tolerance {settings.closed_loop_tolerance * 1e3:.3f} '
                  f'mm')
        active.measured = tip
        if math.hypot(q1 - active.q1, q2 - active.q2) <= settings.position_tolerance:
            return [self._end(ABORTED, reason)], None
        active.giving_up = reason
        return [], self._go_to(q1, q2)
