"""
What the goal executor knows of the driver: ready or why not, and the motions it refused.

:class:`DriverLink` is a part of :class:`~crossstrip_ros.trajectory.executor.GoalExecutor`.
"""

from crossstrip_ros.trajectory.goals import ABORTED


class DriverLink:
    """The driver's state and refusals, as the goal executor takes them (a part of it)."""

    @property
    def driver_ready(self):
        """Return True while the driver says it is ready for motion."""
        return self._driver_ready

    @property
    def refusals(self):
        """Return the driver's count of refused commands as last heard, or None."""
        return self._refusals

    def not_ready(self, now):
        """Return why the joints cannot be moved now ('' if they can): the driver, its states."""
        return self._not_ready(now)

    def on_driver_state(self, ready, reason, now):
        """
        Note whether the driver is ready for motion, and why not.

        A goal executing when the driver stops being ready is aborted at once with the reason;
        goals that come while it is not ready are rejected with it.
        """
        was_ready, self._driver_ready = self._driver_ready, bool(ready)
        self._driver_reason = '' if ready else reason
        self._driver_heard = True
        if self._waiting is not None:
            return self._retry_waiting(now)
        if not ready and self._active is not None and self._active.paused is not None:
            # Paused through a gap, and the driver says why it is not ready: no gap, an end.
            return [self._end(ABORTED, f'driver not ready: {reason}')], None
        if was_ready and not ready and self._active is not None:
            if self._active.stopping is not None:
                # The driver stopped the slides itself (a halt, a fault).
                state, why = self._active.stopping[:2]
                return [self._end(state, f'{why}; driver not ready: {reason}')], None
            return [self._end(ABORTED, f'driver not ready: {reason}')], None
        return [], None

    def on_driver_lost(self, reason, now):
        """
        Note that the driver's state lapsed (its process stopped or hangs): not ready.

        A goal moving then is paused, not ended (Pausing): a stalled process comes back, and
        the goal goes on; one that does not ends it past ``joint_states_pause``.
        """
        self._driver_ready, self._driver_reason = False, reason
        active = self._active
        if active is None or active.stopping is not None or active.paused is not None:
            return [], None
        if active.measuring:
            # At rest and being measured: nothing to hold, and no motion to resume.
            return [self._end(ABORTED, f'driver not ready: {reason}')], None
        return self._pause_or_abort(reason, f'driver not ready: {reason}', now)

    def on_driver_refusals(self, count, reason, now):
        """
        Take the driver's count of refused commands; a new refusal ends the active goal.

        The driver refuses a motion command whole (a trajectory faster than its profile, a
        point beyond its limits): the goal would wait for motion that never comes until
        ``goal_timeout``. It ends aborted with the driver's reason, at rest.
        """
        seen, self._refusals = self._refusals, count
        if seen is None or count <= seen or self._active is None or \
                self._active.stopping is not None:
            return [], None
        return self._stop(ABORTED, f'the driver refused the motion: {reason}', now)

    def _not_ready(self, now):
        """Return why the driver cannot take a goal now ('' if it can)."""
        if not self._driver_ready:
            return f'driver not ready: {self._driver_reason}'
        if not self.joints_current(now):
            return 'no current joint states from the driver'
        return ''
