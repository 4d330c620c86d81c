"""
How the master shuts down: a quick stop, disable at standstill, pre-operational, the bus closed.

A stop in steps, so that its owner's control cycle runs it and keeps publishing meanwhile:
:meth:`MasterShutdown.begin_shutdown`, then the cycle's ordinary steps, each followed by
:meth:`MasterShutdown.advance_shutdown` until it says so, then
:meth:`MasterShutdown.finish_shutdown`;
:meth:`MasterShutdown.shutdown` does all three for an owner without a cycle.

It reports what the drives did, not what it meant them to do (:class:`ShutdownReport`): a stop
that ended at its deadline rather than at standstill, a frame that could not be sent, a drive
that was not heard disabled after the disable -- each makes the stop unclean, and the driver
records it so (the next start does not trust where the slides stand).

:class:`MasterShutdown` is a part of :class:`SlideMaster`.
"""

from dataclasses import dataclass, field
import logging
import time

import can
from crossstrip_ros.cia402 import objects as od
from crossstrip_ros.cia402.statemachine import State
from crossstrip_ros.driver.state import MasterPhase

# One logger for the master and its parts.
_LOG = logging.getLogger('crossstrip_ros.driver.master')

SHUTDOWN_MARGIN = 0.5       # s past the latest stop's deadline (an axis whose step cannot run)
CONFIRM_PERIODS = 10        # feedback periods for a drive to show it is disabled ...
CONFIRM_AT_LEAST = 0.1      # ... and at least this long (s)
_DISABLED = (State.SWITCH_ON_DISABLED, State.NOT_READY_TO_SWITCH_ON, State.FAULT)


@dataclass
class ShutdownReport:
    """What the drives did at shutdown: where the slides rest, and why the stop was unclean."""

    joints: dict = field(default_factory=dict)    # joint -> m, the last feedback
    unclean: str = ''                             # '' for a clean stop

    @property
    def clean(self):
        """Return True if every drive was seen to stop and be disabled."""
        return not self.unclean


class MasterShutdown:
    """The shutdown of the master (a part of SlideMaster)."""

    def begin_shutdown(self, now=None):
        """
        Quick-stop both axes, to be disabled at standstill; return when it is over at the latest.

        The owner's steps carry it on, with :meth:`advance_shutdown` after each.
        """
        now = time.monotonic() if now is None else now
        if self._phase is MasterPhase.STOPPED:
            return now
        self._phase = MasterPhase.STOPPING
        self._shutdown_problems = []
        self._disable_sent_at = None
        for axis in self.axes:
            axis.stops.take_late()           # what stops ended late before is not this one's
            axis.stop_and_disable(now)
        # Each stop ends itself at its deadline; this bound is for an axis whose step cannot
        # run (an SDO job under way).
        self._shutdown_bound = max([axis.stop_deadline for axis in self.axes
                                    if axis.stopping] or [now]) + SHUTDOWN_MARGIN
        return self._shutdown_bound + self._confirm_within

    @property
    def _confirm_within(self):
        return max(CONFIRM_PERIODS * self.config.feedback_period, CONFIRM_AT_LEAST)

    def advance_shutdown(self):
        """
        Carry the shutdown on after a step; return True once it can be finished.

        At standstill (or the stops' deadline) the drives are disabled; once they are seen
        disabled (or their time to show it is up) it is over.
        """
        if self._phase is MasterPhase.STOPPED:
            return True
        if self._phase is not MasterPhase.STOPPING:
            return False
        now = time.monotonic()
        if self._disable_sent_at is None:
            if any(axis.stopping for axis in self.axes) and now < self._shutdown_bound:
                return False
            self._disable_all(now)
            return False
        return now >= self._disable_sent_at + self._confirm_within or all(
            self._seen_disabled(axis) for axis in self.axes)

    def _disable_all(self, now):
        for axis in self.axes:
            joint = axis.config.joint
            if axis.stopping:
                self._shutdown_problems.append(f'{joint}: no standstill seen before the '
                                               f'deadline of its stop; disabled anyway')
                _LOG.warning('%s', self._shutdown_problems[-1])
            self._shutdown_problems += axis.stops.take_late()
            error = axis.disable()
            if error:
                self._shutdown_problems.append(error)
        self._disable_sent_at = now

    def _seen_disabled(self, axis):
        return not axis.operational or (axis.state in _DISABLED
                                        and axis.heard_since(self._disable_sent_at))

    def finish_shutdown(self):
        """Leave the drives pre-operational, close the bus; return the ShutdownReport (or None)."""
        if self._phase is MasterPhase.STOPPED:
            return None
        if self._disable_sent_at is None:
            self._disable_all(time.monotonic())
        problems = self._shutdown_problems
        for axis in self.axes:
            if not self._seen_disabled(axis):
                state = axis.state.value if axis.state else 'nothing heard'
                problems.append(f'{axis.config.joint}: not seen disabled within '
                                f'{self._confirm_within:g} s of the disable (last seen: {state})')
        joints = {name: feedback.position for name, feedback in
                  zip(self.joints, self.feedback()) if feedback.position is not None}
        for axis in self.axes:
            try:
                axis.nmt_command(od.NMT_PRE_OPERATIONAL)
            except (can.CanError, OSError, RuntimeError) as error:
                problems.append(f'{axis.config.joint}: NMT pre-operational not sent: {error}')
                _LOG.error('%s', problems[-1])
        self._phase = MasterPhase.STOPPED
        self._disconnect()
        return ShutdownReport(joints, '; '.join(problems))

    def shutdown(self):
        """
        Stop the drives under control, disable them, leave them pre-operational, close the bus.

        A quick stop, then disable at standstill, stepping the axes itself: it blocks for at
        most each stop's own deadline (the ramp's time plus a margin), after which it disables
        anyway and says so. For an owner without a control cycle, never for a callback.
        Return the ShutdownReport (None if it was stopped already).
        """
        if self._phase is MasterPhase.STOPPED:
            return None
        self.begin_shutdown()
        while not self.advance_shutdown():
            try:
                events = self.step()
            except Exception as error:      # noqa: B902 - the stop ends all the same
                self._shutdown_problems.append(f'a step of the stop failed: '
                                               f'{type(error).__name__}: {error}')
                _LOG.error('%s', self._shutdown_problems[-1])
                break
            for level, message in events:
                getattr(_LOG, level if level in ('info', 'warning', 'error') else 'error')(
                    '%s', message)
            time.sleep(0.002)
        return self.finish_shutdown()
