"""
The master's bus: connecting, our heartbeat and SYNC tied to the control cycle, a failed bus.

A bus whose interface fails is noticed by the frames we cannot send and by the bus going quiet
(:class:`BusWatch`); the master then trips and reopens it. :class:`MasterBus` is a part of
:class:`SlideMaster`.
"""

import logging
import time

import can
from crossstrip_ros.canbus import open_bus
from crossstrip_ros.cia402 import objects as od
from crossstrip_ros.driver.heartbeat import PeriodicSender
from crossstrip_ros.driver.state import MasterPhase

# One logger for the master and its bus.
_LOG = logging.getLogger('crossstrip_ros.driver.master')


class BusWatch(can.Listener):
    """
    Counts the CAN error frames the bus delivers, and keeps the error that ended reception.

    When the interface fails, python-can's receive thread would end with a traceback on
    stderr; the error is kept here instead (the master reports it as a fault), and the thread
    waits quietly until the master stops it (a recover opens the interface again).
    """

    def __init__(self):
        self.count = 0
        self.error = None
        self.notifier = None

    def on_message_received(self, msg):
        if msg.is_error_frame:
            self.count += 1

    def on_error(self, exc):
        self.error = exc
        while self.notifier is not None and not self.notifier.stopped:
            time.sleep(0.05)


class MasterBus:
    """The bus of the master (a part of SlideMaster)."""

    def _connect(self):
        self.bus_watch.error = None
        self.network.connect()
        self.bus_watch.notifier = self.network.notifier
        if self.can_log is not None:
            self.can_log.wrap(self.network.bus)      # what we send; received: a listener

    def _bus_dead(self):
        return self.network.bus is None or self.bus_watch.error is not None

    def _reopen_bus(self):
        """Open the CAN interface again (it failed or vanished), with new senders."""
        self._stop_senders()
        if self.network.notifier is not None:
            self.network.notifier.stop(self.network.NOTIFIER_SHUTDOWN_TIMEOUT)
        try:
            self.network.bus.shutdown()
        except Exception:       # noqa: B902 - the old bus is gone already; nothing to keep
            pass
        self.network.bus = open_bus(self.config.can_interface, self.config.can_channel,
                                    self.config.can_bitrate)
        self._connect()
        self._start_senders()

    def _start_senders(self):
        self.heartbeat = PeriodicSender(self.network, od.HEARTBEAT_BASE
                                        + self.config.master_node_id,
                                        bytes([od.NMT_OPERATIONAL]),
                                        self.config.heartbeat_period, 'heartbeat',
                                        withhold=self.cycle_stalled).start()
        if self.config.feedback_sync:
            self.sync = PeriodicSender(self.network, od.SYNC_COB_ID, b'',
                                       self.config.feedback_period, 'SYNC').start()

    def cycle_stalled(self, now=None):
        """
        Return why our heartbeat must not go out ('' if it may).

        Withheld while step() has not completed lately, and for good once the control cycle
        failed closed (:meth:`SlideMaster.fail_closed`). A master whose cycle stopped (a hung
        thread, a deadlock) no longer supervises the drives; withholding the heartbeat lets
        their consumers fault them, as for a dead process.
        """
        if self.cycle_failure:
            return self.cycle_failure
        gap = (time.monotonic() if now is None else now) - self.stepped_at
        limit = self.cycle_stall_timeout
        if gap > limit:
            return f'the control cycle has not run for {gap:.3f} s (limit {limit} s)'
        return ''

    def _stop_senders(self):
        for sender in (self.heartbeat, self.sync):
            if sender is not None:
                sender.stop()

    def _syncs_sent(self):
        return 0 if self.sync is None else self.sync.sent

    def _disconnect(self):
        self._stop_senders()
        for axis in self.axes:
            axis.close()
        if self._own_bus:
            try:
                self.network.disconnect()
            except (can.CanError, OSError) as error:  # the receive thread had died with it
                _LOG.error('the CAN interface had failed: %s', error)
        else:
            # The bus belongs to the caller: stop our notifier and leave the bus open.
            self.network.notifier.stop(self.network.NOTIFIER_SHUTDOWN_TIMEOUT)
            if self.can_log is not None:
                self.can_log.unwrap(self.network.bus)
            self.network.bus = None
        if self.can_log is not None:
            self.can_log.close()

    def _supervise_bus(self):
        """Trip when no drive was heard while the master itself ran for heartbeat_timeout."""
        seen = tuple(axis.latest_frame for axis in self.axes)
        if seen != self._frames_seen:
            self._frames_seen = seen
            self._quiet_since = self.awake.awake
        quiet = self.awake.awake - self._quiet_since
        if self._phase in (MasterPhase.BOOTING, MasterPhase.STOPPED, MasterPhase.STOPPING) \
                or not all(axis.operational for axis in self.axes):
            return []
        timeout = self.config.heartbeat_timeout
        if quiet > timeout:
            return self._trip(f'no frame from any drive for {quiet:.3f} s while the master '
                              f'ran (timeout {timeout} s): the bus or the drives are silent')
        heartbeat = self.heartbeat
        if heartbeat is not None and not heartbeat.running:
            return self._trip(f'our heartbeat stopped ({heartbeat.crashed or "stopped"}); '
                              f'the drives fault within consumer_timeout')
        # Sends failing (not a pause of the process: that the drives judge for themselves).
        if heartbeat is not None and heartbeat.failing and heartbeat.age() > \
                0.5 * self.config.consumer_timeout:
            return self._trip(f'our heartbeat has not gone out for {heartbeat.age():.3f} s '
                              f'({heartbeat.last_error}); the drives fault within '
                              f'consumer_timeout')
        return []
