"""
How the master trips and recovers.

Both axes are quick-stopped on any fault and motion is refused until ``recover`` restores
operation (a reboot of the drives where a reset cannot clear them).

:class:`MasterFaults` is a part of :class:`SlideMaster`.
"""

import logging
import math
import time

from crossstrip_ros.canbus import BusError
from crossstrip_ros.driver.boot import ZEROING_METHODS
from crossstrip_ros.driver.state import MasterPhase

# One logger for the master and its parts.
_LOG = logging.getLogger('crossstrip_ros.driver.master')


class MasterFaults:
    """The faults of the master (a part of SlideMaster)."""

    def recover(self):
        """Reset faults, reconfigure drives that lost their link, and re-enable."""
        if self._phase is MasterPhase.STOPPED:
            return False, 'the driver is stopped'
        if self.cycle_failure:
            return False, f'cannot recover: {self.cycle_failure}; start the driver again'
        if self.fatal:
            return False, (f'cannot recover: {self.fatal}; change the parameter (or the '
                           f'dictionary) and start the driver again')
        reopened = self._own_bus and self._bus_dead()
        if reopened:
            try:
                self._reopen_bus()
            except BusError as error:
                return False, f'cannot recover: {error}'
        bus_now = self.bus_now
        for axis in self.axes:
            # A drive keeps its configuration only if its link never broke: on a new interface,
            # or with no frame from it lately, it is booted and configured again.
            alive = not reopened and axis.link_alive(bus_now) and axis.heard_within(
                self.config.heartbeat_timeout)
            axis.forgive_faults()
            if not alive or axis.busy:
                axis.start_boot(keep_homing=True)
            axis.enable()
        # Silence is judged again from the first frame after the recover (the bus may have
        # been gone, and the last frames heard are old).
        self._watch_after = bus_now if bus_now is not None else -math.inf
        self._quiet_since = self.awake.awake
        self.fault = ''
        # An axis that lost its reference (it restarted) is homed again by itself only with a
        # method that finds a switch; one that zeroes the current position waits for home.
        lost = [a for a in self.axes if not a.homed]
        for axis in lost:
            if axis.config.homing_method in ZEROING_METHODS and not axis.unreferenced:
                axis.unreferenced = ('the drive restarted by itself (its position reference '
                                     'is lost)')
        self._boot_returns_to = None       # a recover ends enabled, whatever booted before
        self._home_pending = self._homes and (self._home_pending or any(
            a.config.homing_method not in ZEROING_METHODS for a in lost))
        self._phase = MasterPhase.BOOTING if any(axis.busy for axis in self.axes) \
            else MasterPhase.ENABLING
        return True, 'recovering'

    def _reference_lost(self, axis, why):
        """Handle an axis that lost its reference in a restart: home it, or wait for ``home``."""
        if axis.config.homing_method in ZEROING_METHODS:
            axis.unreferenced = why
        else:
            self._home_pending = True        # a switch finds the reference again by itself
        return [('warning', f'{axis.config.joint}: {why}')]

    def _trip(self, reason, interface_failed=False):
        if self._phase in (MasterPhase.FAULT, MasterPhase.STOPPING):
            if self._phase is MasterPhase.STOPPING and reason not in self._shutdown_problems:
                # The stop under way goes on; what it meets is in its report.
                self._shutdown_problems.append(reason)
                self.fault = self.fault or reason
                return [('error', f'{reason} (while stopping)')]
            return []
        if interface_failed or (self._own_bus and self._bus_dead()):
            reason = (f'the CAN interface {self.config.can_interface}:'
                      f'{self.config.can_channel} failed ({reason})')
        self._phase = MasterPhase.FAULT
        self.fault = reason
        self._also_reported = set()
        self.tripped_at = time.time()      # on the bus's clock (python-can stamps frames so)
        for axis in self.axes:
            axis.quick_stop()
        return [('error', f'{reason}; both axes quick-stopped, motion refused until recover')]

    def _report_in_fault(self, reason):
        """
        Report, once per fault, an axis's own error that the fault in force would hide.

        Both drives that do not boot, say: the first to fail trips, the other fails a moment
        later and must be heard too (no error passes silently).
        """
        if self._phase is not MasterPhase.FAULT or reason == self.fault or \
                reason in self._also_reported:
            return []
        self._also_reported.add(reason)
        return [('error', f'{reason} (while in fault: {self.fault})')]
