"""
A goal's status as the executor reports it: the state, the reason, the phase and its values.

:class:`StatusReports` is a part of :class:`GoalExecutor`.
"""

import math

from crossstrip_ros.trajectory.closed_loop import in_plane_error
from crossstrip_ros.trajectory.goals import ABORTED, CANCELED, EXECUTING, GoalStatus, PREEMPTED, \
    REJECTED
from crossstrip_ros.validation import is_finite_number


class StatusReports:
    """The statuses of the goal executor (a part of GoalExecutor)."""

    @staticmethod
    def _phase(active):
        """Return what the goal does now: approaching, dithering, measuring, correcting, paused."""
        if active.paused is not None:
            return 'paused'
        if active.measuring:
            return 'measuring'
        if active.iterations:
            return 'correcting'
        return 'approaching' if active.index == 0 else 'dithering'

    def _dithered(self):
        """Return the dither cycles a goal has done once its dither is over."""
        return self.settings.dither_cycles if self.settings.dither_enabled else 0

    def _dither_cycle(self, index):
        # Set-point 0 is the approach; 1, 2 are cycle 1 (+A, -A), 3, 4 cycle 2, ...; the last
        # (the return to the set point) still belongs to the last cycle.
        if index == 0:
            return 0
        return min((index + 1) // 2, self.settings.dither_cycles)

    def _status(self, goal, state, reason='', dither_cycle=None):
        values = {'goal_x': goal.x, 'goal_z': goal.z}
        active = self._active
        if active is not None and active.goal is goal:
            values['q1'], values['q2'] = active.q1, active.q2          # the IK solution
        elif self._joints is not None:
            values['q1'], values['q2'] = self._joints[0], self._joints[1]   # measured
        else:
            values['q1'] = values['q2'] = math.nan
        values['tip_error'] = self._tip_error(goal)
        if active is not None and active.goal is goal:
            if active.measured is not None and state.terminal:
                values['measured_error'] = in_plane_error((goal.x, goal.z), active.measured)
                values['out_of_plane'] = active.measured[1]
            if self.settings.closed_loop:
                values['iterations'] = active.iterations
            values['path'] = active.path
            values['dither_amplitude'], values['dither_q2_amplitude'] = active.dither
        if state is EXECUTING and active is not None and active.goal is goal:
            values['phase'] = self._phase(active)
            if dither_cycle is None:
                dither_cycle = self._dither_cycle(active.index) if values['phase'] in (
                    'approaching', 'dithering', 'paused') else self._dithered()
        if dither_cycle is not None:
            values['dither_cycle'] = dither_cycle
        if state in (REJECTED, ABORTED, PREEMPTED, CANCELED) and not reason:
            reason = state
        return GoalStatus(goal.goal_id, state, reason, values)

    def _tip_error(self, goal):
        if self._joints is None:
            return math.nan
        q1, q2 = self._joints[0], self._joints[1]
        try:
            x, z = self.model.tip(q1, q2)
        except ValueError:
            return math.nan
        if not all(is_finite_number(v) for v in (goal.x, goal.z)):
            return math.nan
        return float(math.hypot(x - goal.x, z - goal.z))
