"""
A goal that rides through a gap: late joint states or a lapsed driver pause it, not end it.

:class:`Pausing` is a part of :class:`~crossstrip_ros.trajectory.executor.GoalExecutor`.

A busy machine can stall a process for half a second: the joint states stop coming, or the
driver's state lapses (its liveliness), while nothing is wrong with the robot. That is an
honest reason to stop the slides, not to throw the goal away. So the slides are told to hold
(the stop, as an abort would send it) and the goal waits -- ``joint_states_pause`` s at most --
for the driver to be ready and its joint states to show the slides at rest. Then it resumes
from where they stand: the move to its current set-point is planned again from there (the
straight tip path of its approach, or the joint line of a bounded dither). Past the pause it
aborts with its reason; a driver that says it is not ready (a fault, a halt) ends it at once.
``joint_states_pause: 0`` aborts at once, as before.
"""

from crossstrip_ros.trajectory.goals import ABORTED, EXECUTING, STOP, STOP_RESEND, \
    STOP_REST_STATES
from crossstrip_ros.trajectory.moves import sent


class Pausing:
    """The pauses of the goal executor (a part of GoalExecutor)."""

    def _pause_or_abort(self, why, abort_reason, now):
        """Pause the active goal for ``why`` (or abort it, with no pause allowed)."""
        if self.settings.joint_states_pause <= 0.0:
            return [self._end(ABORTED, abort_reason)], STOP
        active = self._active
        active.paused = (now, why, now)
        active.settled_since = None
        note = f'paused: {why}; the slides were told to hold'
        return [self._status(active.goal, EXECUTING, note)], STOP

    def _paused_joint_state(self, now):
        """Resume once the driver is ready and the slides at rest; repeat the stop until then."""
        active = self._active
        if self._driver_ready and self._at_rest_count >= STOP_REST_STATES:
            return self._resume(now)
        if now - active.paused[2] > STOP_RESEND:
            active.paused = active.paused[:2] + (now,)
            return [], STOP
        return [], None

    def _paused_tick(self, now):
        """Abort a goal paused for longer than ``joint_states_pause``, with why."""
        active = self._active
        since, why, _ = active.paused
        if now - since <= self.settings.joint_states_pause:
            return [], None
        if not self._driver_ready:
            reason = f'driver not ready: {self._driver_reason}'
        elif not self.joints_current(now):
            gap = now - self._joints[4] if self._joints else now - active.started
            reason = (f'joint states lost: none for {gap:.3f} s (timeout '
                      f'{self.settings.joint_states_timeout} s)')
        else:
            reason = 'the slides were not seen at rest'
        why = (f'{reason}; paused {now - since:.3f} s (joint_states_pause '
               f'{self.settings.joint_states_pause} s) after {why}')
        if self.joints_current(now):
            # The slides can be watched: the goal ends once they are seen at rest (Stopping).
            active.paused = None
            return self._stop(ABORTED, why, now)
        return [self._end(ABORTED, f'{why}; the slides were told to stop')], STOP

    def _resume(self, now):
        """Go on from where the slides stand: the current set-point's move planned anew."""
        active = self._active
        since, why, _ = active.paused
        active.paused = None
        here = (float(self._joints[0]), float(self._joints[1]))
        note = (f'resumed after {now - since:.3f} s paused ({why}): re-planned from q1 '
                f'{here[0] * 1e3:.3f} mm, q2 {here[1] * 1e3:.3f} mm')
        return [self._status(active.goal, EXECUTING, note)], self._command_from(active, here)

    def _command_from(self, active, here):
        """Return the command that takes the slides from ``here`` to the current set-point."""
        target = tuple(active.set_points[active.index])
        if active.index == 0 and not active.iterations:
            if active.path != 'straight':
                return target
            path = self._straight(active.goal, here, target)
            return sent(path) if not path.reason and path.duration > 0.0 else target
        # As the dither and the corrections move (Moves._dither_step): joint lines with a bound.
        lines = self.settings.dither_max_sweep > 0.0 if active.iterations else active.dither[1]
        return self._joint_line(here, target) if lines else target
