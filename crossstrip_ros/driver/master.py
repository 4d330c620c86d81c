"""
The CiA 402 master for the two slides: one CAN bus, a heartbeat, and a step function.

:class:`SlideMaster` owns the canopen network and the axes. Its commands (enable, home, halt,
recover, move) return at once with (accepted, reason); the work happens in :meth:`step`, which
the owner calls periodically (the driver node from a timer) and which never blocks.
"""

import logging
import math
import time

import can
import can.broadcastmanager
import canopen
from crossstrip_ros.cia402 import objects as od
from crossstrip_ros.cia402 import statemachine as sm
from crossstrip_ros.cia402.statemachine import State
from crossstrip_ros.driver.axis import Axis, AxisError, load_dictionary

_LOG = logging.getLogger(__name__)

STARTING, ENABLING, HOMING, READY = 'starting', 'enabling', 'homing', 'ready'
DISABLED, HALTED, FAULT, STOPPED = 'disabled', 'halted', 'fault', 'stopped'


class BusError(Exception):
    """The CAN interface could not be opened; the message is one line for the user."""


def open_bus(interface, channel, bitrate):
    """Open a python-can bus, turning every way it can fail into one BusError line."""
    try:
        return can.Bus(interface=interface, channel=channel, bitrate=bitrate)
    except (can.CanError, OSError, ValueError, ImportError, NotImplementedError,
            KeyError) as error:
        raise BusError(f'cannot open CAN interface {interface!r} channel {channel!r}: '
                       f'{error}') from None


class ErrorFrameCounter(can.Listener):
    """Counts the CAN error frames the bus delivers (shown on diagnostics)."""

    def __init__(self):
        self.count = 0

    def on_message_received(self, msg):
        if msg.is_error_frame:
            self.count += 1


class SlideMaster:
    """
    Boot, configure, enable, home, move and supervise the slide drives.

    Parameters
    ----------
    config : MasterConfig
    bus : can.BusABC, optional
        An open bus to use (tests); by default one is opened from the configuration.
    home_on_start : bool
        Home both axes once they are enabled after start.

    """

    def __init__(self, config, bus=None, home_on_start=True):
        self.config = config
        # Check the object dictionaries before touching the bus: a bad EDS is a set-up error.
        dictionaries = [load_dictionary(axis.eds, axis.node_id, axis.joint)
                        for axis in config.axes]
        self._own_bus = bus is None
        if bus is None:
            bus = open_bus(config.can_interface, config.can_channel, config.can_bitrate)
        self.network = canopen.Network(bus)
        self.error_frames = ErrorFrameCounter()
        self.network.listeners.append(self.error_frames)
        self.network.connect()
        self._heartbeat = self._sync = None
        self.axes = []
        try:
            for axis, dictionary in zip(config.axes, dictionaries):
                self.axes.append(Axis(axis, config, self.network, dictionary))
        except Exception:
            self._disconnect()
            raise
        self.status = STARTING
        self.fault = ''
        self._home_pending = home_on_start
        self._start_heartbeat()

    # -- life cycle ---------------------------------------------------------------------------

    def _bus_dead(self):
        bus = self.network.bus
        return bus is None or getattr(bus, '_is_shutdown', False) or (
            self.network.notifier is not None and self.network.notifier.exception is not None)

    def _reopen_bus(self):
        """Open the CAN interface again (it failed or vanished), with a new heartbeat."""
        for task in (self._heartbeat, self._sync):
            if task is not None:
                task.stop()
        if self.network.notifier is not None:
            self.network.notifier.stop(self.network.NOTIFIER_SHUTDOWN_TIMEOUT)
        try:
            self.network.bus.shutdown()
        except Exception:       # noqa: B902 - the old bus is gone already; nothing to keep
            pass
        self.network.bus = open_bus(self.config.can_interface, self.config.can_channel,
                                    self.config.can_bitrate)
        self.network.connect()
        self._start_heartbeat()

    def _periodic(self, can_id, data, period):
        # Our own thread, never the interface's cyclic transmission: some interfaces (the
        # python-can-remote hub, adapters with on-board cyclic messages) keep sending after
        # this process dies, and then the drives would not notice that the master is gone.
        message = can.Message(arbitration_id=can_id, data=data, is_extended_id=False)
        return can.broadcastmanager.ThreadBasedCyclicSendTask(
            self.network.bus, self.network.send_lock, message, period,
            on_error=self._periodic_error)

    def _periodic_error(self, error):
        _LOG.error('periodic CAN message not sent: %s', error)
        return False                    # stop: the heartbeat is gone, the drives will notice

    def _start_heartbeat(self):
        self._heartbeat = self._periodic(od.HEARTBEAT_BASE + self.config.master_node_id,
                                         bytes([od.NMT_OPERATIONAL]),
                                         self.config.heartbeat_period)
        if self.config.feedback_sync:
            self._sync = self._periodic(od.SYNC_COB_ID, b'', self.config.feedback_period)

    def start(self):
        """Boot and configure every drive (the rest follows in step())."""
        self.status = STARTING
        self.fault = ''
        for axis in self.axes:
            axis.power_target = None
            axis.start_boot()

    def shutdown(self, timeout=0.5):
        """
        Stop and disable the drives, leave them pre-operational, then close the bus.

        Blocks for at most ``timeout`` seconds while the drives ramp down; meant for the end of
        the process, never for a callback.
        """
        deadline = time.monotonic() + timeout
        for axis in self.axes:
            axis.quick_stop()
        while time.monotonic() < deadline and any(
                axis.operational and axis.state is State.OPERATION_ENABLED
                for axis in self.axes):
            time.sleep(0.005)
        for axis in self.axes:
            if axis.operational:
                axis._send(sm.DISABLE_VOLTAGE)
        for axis in self.axes:
            self.network.send_message(od.NMT_COB_ID, bytes([od.NMT_PRE_OPERATIONAL,
                                                            axis.config.node_id]))
        self.status = STOPPED
        self._disconnect()

    def _disconnect(self):
        for task in (self._heartbeat, self._sync):
            if task is not None:
                task.stop()
        for axis in self.axes:
            axis.close()
        if self._own_bus:
            self.network.disconnect()
        else:
            # The bus belongs to the caller: stop our notifier and leave the bus open.
            self.network.notifier.stop(self.network.NOTIFIER_SHUTDOWN_TIMEOUT)
            self.network.bus = None

    # -- commands (return at once) ------------------------------------------------------------

    def enable(self, on):
        """Enable (operation enabled) or disable (switch on disabled) both drives."""
        if self.status in (FAULT, STOPPED):
            return False, f'cannot {"enable" if on else "disable"}: {self.describe()}'
        if self.status == STARTING:
            return False, f'cannot {"enable" if on else "disable"} yet: {self.describe()}'
        target = State.OPERATION_ENABLED if on else State.SWITCH_ON_DISABLED
        for axis in self.axes:
            axis.power_target = target
        self.status = ENABLING if on else DISABLED
        return True, 'enabling' if on else 'disabled'

    def home(self):
        """Run the configured homing on both axes."""
        if self.status not in (READY, HALTED, DISABLED, ENABLING):
            return False, f'cannot home: {self.describe()}'
        self._home_pending = True
        for axis in self.axes:
            axis.power_target = State.OPERATION_ENABLED
        self.status = ENABLING
        return True, 'homing'

    def halt(self):
        """Quick stop both axes; they hold position until enable or recover."""
        if self.status == STOPPED:
            return False, 'the driver is stopped'
        for axis in self.axes:
            axis.quick_stop()
        if self.status != FAULT:
            self.status = HALTED
        return True, 'quick stop on both axes'

    def recover(self):
        """Reset faults, reconfigure drives that lost their link, and re-enable."""
        if self.status == STOPPED:
            return False, 'the driver is stopped'
        if self._own_bus and self._bus_dead():
            try:
                self._reopen_bus()
            except BusError as error:
                return False, f'cannot recover: {error}'
        now = time.monotonic()
        for axis in self.axes:
            axis.watch_from(now)
            if not axis.link_alive(self.config.heartbeat_timeout, self.config.stale_timeout) \
                    or axis.busy:
                axis.start_boot(keep_homing=True)
            axis.power_target = State.OPERATION_ENABLED
        self.fault = ''
        self._home_pending = self._home_pending or not all(a.homed for a in self.axes)
        self.status = STARTING if any(axis.busy for axis in self.axes) else ENABLING
        return True, 'recovering'

    @property
    def joints(self):
        """Return the joint names, in axis order."""
        return [axis.config.joint for axis in self.axes]

    def check(self, positions):
        """Return why set-points (dict joint -> m) are unacceptable, or '' if they are fine."""
        by_joint = {axis.config.joint: axis for axis in self.axes}
        for joint, value in positions.items():
            if joint not in by_joint:
                return f'unknown joint {joint!r} (joints: {", ".join(by_joint)})'
            if isinstance(value, bool) or not isinstance(value, (int, float)) \
                    or not math.isfinite(value):
                return f'{joint}: position {value!r} is not a finite number'
            low, high = by_joint[joint].config.limits
            if not low <= value <= high:
                return f'{joint}: position {value!r} m is outside its limits [{low}, {high}] m'
        return ''

    def move(self, positions):
        """
        Send set-points, a dict joint -> position (m); return (accepted, reason).

        Rejected, with the reason, unless the driver is ready and every value is finite and
        within its joint's limits; nothing is clamped.
        """
        if self.status != READY:
            return False, f'motion refused: {self.describe()}'
        reason = self.check(positions)
        if reason:
            return False, reason
        by_joint = {axis.config.joint: axis for axis in self.axes}
        try:
            for joint, value in positions.items():
                by_joint[joint].move(float(value))
        except AxisError as error:
            self._trip(str(error))
            return False, str(error)
        return True, ''

    # -- the cycle ----------------------------------------------------------------------------

    def step(self, now=None):
        """Supervise and advance both axes; return the (level, message) events of this cycle."""
        now = time.monotonic() if now is None else now
        events = []
        for axis in self.axes:
            reason = axis.supervise(now)
            if reason:
                events += self._trip(reason)
            try:
                events += axis.step(now)
            except AxisError as error:
                events += self._trip(str(error))
        if self.status == STARTING and all(axis.operational and not axis.busy
                                           for axis in self.axes):
            for axis in self.axes:
                axis.power_target = State.OPERATION_ENABLED
            self.status = ENABLING
        if self.status == ENABLING and all(axis.state is State.OPERATION_ENABLED
                                           for axis in self.axes):
            if self._home_pending:
                self._home_pending = False
                for axis in self.axes:
                    axis.start_homing(now)
                self.status = HOMING
            else:
                self.status = READY
                events.append(('info', 'drives enabled; ready for motion'))
        if self.status == HOMING and not any(axis.homing for axis in self.axes):
            self.status = READY
            events.append(('info', 'homing done; ready for motion'))
        return events

    def _trip(self, reason):
        if self.status == FAULT:
            return []
        self.status = FAULT
        self.fault = reason
        for axis in self.axes:
            axis.quick_stop()
        return [('error', f'{reason}; both axes quick-stopped, motion refused until recover')]

    def describe(self):
        """Return the master's state in words (for rejections and diagnostics)."""
        if self.status == FAULT:
            return f'fault: {self.fault}; call recover'
        return {
            STARTING: 'starting (booting and configuring the drives)',
            ENABLING: 'enabling the drives',
            HOMING: 'homing',
            READY: 'ready',
            DISABLED: 'disabled; call enable',
            HALTED: 'halted; call enable or recover',
            STOPPED: 'stopped',
        }[self.status]
