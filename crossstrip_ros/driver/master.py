"""
The CiA 402 master for the two slides: one CAN bus, a heartbeat, and a step function.

:class:`SlideMaster` owns the canopen network and the axes. Its commands (enable, home, halt,
recover, move) return at once with (accepted, reason); the work happens in :meth:`step`, which
the owner calls periodically (the driver node from a timer) and which never blocks.
"""

import enum
import logging
import math
import time

import can
import canopen
from crossstrip_ros.canbus import BusError, open_bus
from crossstrip_ros.cia402 import objects as od
from crossstrip_ros.cia402.statemachine import State
from crossstrip_ros.driver.axis import Axis, AxisError, load_dictionary, SendError
from crossstrip_ros.driver.boot import ConfigurationError, NO_HOMING, ZEROING_METHODS
from crossstrip_ros.driver.commands import limit_violation
from crossstrip_ros.driver.heartbeat import PeriodicSender
from crossstrip_ros.driver.state import DriverState
from crossstrip_ros.driver.supervision import AwakeClock

_LOG = logging.getLogger(__name__)

__all__ = ['BusError', 'BusWatch', 'SlideMaster', 'open_bus']


class _Phase(enum.Enum):
    """The master's own steps; :data:`_PUBLIC` says which DriverState each one shows."""

    BOOTING = 'starting: booting and configuring the drives'
    CONFIGURED = 'configured; the drives are disabled until enabled'
    ENABLING = 'starting: enabling the drives'
    HOMING = 'homing'
    READY = 'ready'
    DISABLED = 'disabled; call enable'
    HALTED = 'halted; call enable or recover'
    NOT_HOMED = 'not homed'
    FAULT = 'fault'
    STOPPING = 'stopping: bringing the drives to standstill, then disabling them'
    STOPPED = 'stopped'


_PUBLIC = {_Phase.BOOTING: DriverState.STARTING, _Phase.CONFIGURED: DriverState.HALTED,
           _Phase.ENABLING: DriverState.STARTING,
           _Phase.HOMING: DriverState.HOMING, _Phase.READY: DriverState.READY,
           _Phase.DISABLED: DriverState.HALTED, _Phase.HALTED: DriverState.HALTED,
           _Phase.NOT_HOMED: DriverState.HALTED,
           _Phase.FAULT: DriverState.FAULT, _Phase.STOPPING: DriverState.HALTED,
           _Phase.STOPPED: DriverState.STOPPED}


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


def profile_errors(writes, timeout):
    """
    Wait for the profile writes of :meth:`SlideMaster.set_profile`; return {joint: error}.

    Only the joints whose write failed are in it (empty when all succeeded); such a drive was
    written back to its old profile (see :meth:`Axis.set_profile`).
    """
    errors = {}
    for joint, write in writes:
        try:
            write.result(timeout)
        except Exception as error:      # noqa: B902 - SDO, CAN and timeout errors alike
            errors[joint] = str(error) or type(error).__name__
    return errors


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
    unclean_stop : str
        Why the previous driver's stop was not clean ('' if it was): axes homed on their
        current position (methods 35, 37) are then not homed at start but wait for ``home``.
    enable_after_boot : bool
        Enable the drives once booted (False: stay configured and disabled until
        :meth:`enable`, as a lifecycle node's configure leaves them).

    """

    def __init__(self, config, bus=None, home_on_start=True, unclean_stop='',
                 enable_after_boot=True):
        self.config = config
        self.enable_after_boot = enable_after_boot
        # Check the object dictionaries before touching the bus: a bad EDS is a set-up error.
        dictionaries = [load_dictionary(axis.eds, axis.node_id, axis.joint)
                        for axis in config.axes]
        self._own_bus = bus is None
        if bus is None:
            bus = open_bus(config.can_interface, config.can_channel, config.can_bitrate)
        self.network = canopen.Network(bus)
        self.bus_watch = BusWatch()
        self.network.listeners.append(self.bus_watch)
        self._connect()
        self.heartbeat = self.sync = None
        self.axes = []
        try:
            for axis, dictionary in zip(config.axes, dictionaries):
                self.axes.append(Axis(axis, config, self.network, dictionary, self._syncs_sent))
        except Exception:
            self._disconnect()
            raise
        self._phase = _Phase.BOOTING
        self.fault = ''
        self.tripped_at = None
        self.fatal = ''                # a configuration that does not fit the drives
        self._homes = any(axis.homing_method != NO_HOMING for axis in config.axes)
        self._home_pending = home_on_start and self._homes
        if unclean_stop and any(a.config.homing_method in ZEROING_METHODS for a in self.axes):
            # Homing where the slides stand now would shift the joint frame without a word.
            self._home_pending = False
            for axis in self.axes:
                if axis.config.homing_method in ZEROING_METHODS:
                    axis.unreferenced = f'{unclean_stop}: the slides may have moved since'
        self.awake = AwakeClock()
        self.stepped_at = time.monotonic()    # when step() last ran (the heartbeat checks it)
        self.cycle_stall_timeout = config.cycle_stall_timeout    # the node's rate may change
        self._frames_seen = None       # the drives' latest frame times at the last step
        self._quiet_since = 0.0        # awake time of the last step that saw a new frame
        self._watch_after = None       # after a recover: the bus time silence is judged after
        self._start_senders()

    # -- state --------------------------------------------------------------------------------

    @property
    def state(self):
        """Return the DriverState."""
        return _PUBLIC[self._phase]

    @property
    def reason(self):
        """Return why the driver is in its state, in words ('ready' when ready)."""
        if self._phase is _Phase.FAULT:
            return f'fault: {self.fault}; call recover'
        if self._phase is _Phase.NOT_HOMED:
            lost = '; '.join(f'{a.config.joint}: {a.unreferenced}' for a in self.axes
                             if a.unreferenced)
            return (f'not homed ({lost}); check where the slides stand, then call home '
                    f'(homing method {self.config.axes[0].homing_method} zeroes the current '
                    f'position)')
        return self._phase.value

    def describe(self):
        """Return the state and its reason in words (for rejections and diagnostics)."""
        return self.reason

    @property
    def bus_now(self):
        """Return the bus time of the newest frame from any drive (None before any)."""
        times = [t for t in (axis.latest_frame for axis in self.axes) if t is not None]
        return max(times) if times else None

    def feedback(self):
        """Return every axis's Feedback, ages by the bus's clock."""
        bus_now = self.bus_now
        return [axis.feedback(bus_now) for axis in self.axes]

    # -- life cycle ---------------------------------------------------------------------------

    def _connect(self):
        self.bus_watch.error = None
        self.network.connect()
        self.bus_watch.notifier = self.network.notifier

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
        Return why our heartbeat must not go out ('' if it may): step() has not run lately.

        A master whose cycle stopped (a hung thread, a deadlock) no longer supervises the
        drives; withholding the heartbeat lets their consumers fault them, as for a dead process.
        """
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

    def start(self):
        """Boot and configure every drive (the rest follows in step())."""
        self._phase = _Phase.BOOTING
        self.fault = ''
        self.tripped_at = None
        self.fatal = ''                # a configuration that does not fit the drives
        for axis in self.axes:
            axis.power_target = None
            axis.start_boot()

    def shutdown(self):
        """
        Stop the drives under control, disable them, leave them pre-operational, close the bus.

        A quick stop, then disable at standstill, stepping the axes itself: it blocks for at
        most each stop's own deadline (the ramp's time plus a margin), after which it disables
        anyway and says so. Meant for the end of the process, never for a callback.
        """
        if self._phase is _Phase.STOPPED:
            return
        self._phase = _Phase.STOPPING
        now = time.monotonic()
        for axis in self.axes:
            axis.stop_and_disable(now)
        # Each stop ends itself at its deadline; this bound is for an axis whose cycle cannot
        # run (an SDO job under way).
        bound = max([axis.stop_deadline for axis in self.axes if axis.stopping] or [now]) + 0.5
        while any(axis.stopping for axis in self.axes) and time.monotonic() < bound:
            for level, message in self.step():
                getattr(_LOG, level if level in ('info', 'warning', 'error') else 'error')(
                    '%s', message)
            time.sleep(0.002)
        for axis in self.axes:
            if axis.stopping:
                _LOG.warning('%s: no standstill seen before the deadline of its stop; '
                             'disabling anyway', axis.config.joint)
            axis.disable()
        for axis in self.axes:
            try:
                axis.nmt_command(od.NMT_PRE_OPERATIONAL)
            except (can.CanError, OSError, RuntimeError) as error:
                _LOG.error('%s: NMT pre-operational not sent: %s', axis.config.joint, error)
        self._phase = _Phase.STOPPED
        self._disconnect()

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
            self.network.bus = None

    # -- commands (return at once) ------------------------------------------------------------

    def enable(self, on):
        """
        Enable (operation enabled) or disable (switch on disabled) both drives.

        Disabling is a controlled stop: quick stop, then disable at standstill (a drive in
        fault stays so; the other is disabled all the same).
        """
        verb = 'enable' if on else 'disable'
        if self._phase in (_Phase.STOPPED, _Phase.STOPPING) or (
                on and self._phase is _Phase.FAULT):
            return False, f'cannot {verb}: {self.reason}'
        if self._phase is _Phase.BOOTING:
            return False, f'cannot {verb} yet: {self.reason}'
        now = time.monotonic()
        for axis in self.axes:
            if on:
                axis.enable()
            else:
                axis.stop_and_disable(now)
        if self._phase is not _Phase.FAULT:
            self._phase = _Phase.ENABLING if on else _Phase.DISABLED
        return True, 'enabling' if on else 'disabling at standstill'

    def stop_motion(self):
        """
        Brake both axes on their profile deceleration and hold where they stop.

        What cancel and abort of a goal and an empty joint_trajectory ask for; the driver stays
        ready (the next command is judged from scratch). Answered at once; the hold follows at
        standstill in :meth:`step`.
        """
        if self._phase is not _Phase.READY:
            return False, f'nothing to stop: {self.reason}'
        now = time.monotonic()
        try:
            braking = [axis.config.joint for axis in self.axes if axis.brake_to_hold(now)]
        except AxisError as error:
            self._trip(str(error), isinstance(error, SendError))
            return False, str(error)
        return True, f'braking {", ".join(braking) or "nothing (at rest)"} to a hold'

    @property
    def stopping(self):
        """Return True while a stop waits for standstill on any axis."""
        return any(axis.stopping for axis in self.axes)

    @property
    def quick_stop_no_hold(self):
        """Return why a quick stop will not hold on some drive ('' when both hold)."""
        return '; '.join(axis.quick_stop_no_hold for axis in self.axes
                         if axis.quick_stop_no_hold)

    def home(self):
        """Run the configured homing on both axes."""
        if not self._homes:
            return False, 'no homing configured (homing_method 0: absolute positions)'
        if self._phase not in (_Phase.READY, _Phase.HALTED, _Phase.DISABLED, _Phase.CONFIGURED,
                               _Phase.ENABLING, _Phase.NOT_HOMED):
            return False, f'cannot home: {self.reason}'
        shifts = self._zeroing_shifts()
        self._home_pending = True
        for axis in self.axes:
            axis.enable()
        self._phase = _Phase.ENABLING
        return True, '; '.join(['homing'] + shifts)

    def _zeroing_shifts(self):
        """
        Warn of each homed axis that homing on the current position will move its frame.

        Methods 35 and 37 make zero wherever the slide stands: on an axis already homed, the
        joint frame shifts by where it stands now. Said at once (log and diagnostics), not
        found out at the next goal.
        """
        shifts = []
        for axis, feedback in zip(self.axes, self.feedback()):
            if not axis.homed or axis.config.homing_method not in ZEROING_METHODS \
                    or feedback.position is None:
                continue
            shift = feedback.position - axis.config.offset
            if abs(shift) < 0.5 / axis.config.counts_per_meter:
                continue
            text = (f'{axis.config.joint}: homing method {axis.config.homing_method} makes zero '
                    f'where the slide stands: its joint frame shifts by {shift * 1e3:+.3f} mm '
                    f'(it reads {feedback.position:.6f} m now, {axis.config.offset:.6f} m after)')
            # The latest shift only: diagnostics show what the last homing does.
            axis.warnings[:] = [w for w in axis.warnings
                                if not w.startswith(f'{axis.config.joint}: homing method')]
            axis.warnings.append(text)
            _LOG.warning('%s', text)
            shifts.append(text)
        return shifts

    def halt(self):
        """Quick stop both axes; they hold position (where they can) until enable or recover."""
        if self._phase in (_Phase.STOPPED, _Phase.STOPPING):
            return False, f'the driver is {self.reason}'
        now = time.monotonic()
        for axis in self.axes:
            axis.quick_stop(now)
        if self._phase is not _Phase.FAULT:
            self._phase = _Phase.HALTED
        return True, 'quick stop on both axes'

    def recover(self):
        """Reset faults, reconfigure drives that lost their link, and re-enable."""
        if self._phase is _Phase.STOPPED:
            return False, 'the driver is stopped'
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
        self._home_pending = self._homes and (self._home_pending or any(
            a.config.homing_method not in ZEROING_METHODS for a in lost))
        self._phase = _Phase.BOOTING if any(axis.busy for axis in self.axes) \
            else _Phase.ENABLING
        return True, 'recovering'

    def set_profile(self, axes):
        """
        Write the motion profiles of ``axes`` (AxisConfigs, in axis order) to the drives.

        Return the writes under way as (joint, Future) pairs, see :func:`profile_errors`; each
        axis takes its new profile once its drive holds it. Raise ValueError, with nothing
        written, while a drive is not configured (booting, silent) or where a profile exceeds
        the drive's maxima.
        """
        for axis, config in zip(self.axes, axes):
            refusal = axis.profile_refusal(config)
            if refusal:
                raise ValueError(refusal)
        return [(axis.config.joint, axis.set_profile(config))
                for axis, config in zip(self.axes, axes)]

    @property
    def joints(self):
        """Return the joint names, in axis order."""
        return [axis.config.joint for axis in self.axes]

    def check(self, positions):
        """Return why set-points (dict joint -> m) are unacceptable, or '' if they are fine."""
        return limit_violation(positions, {axis.config.joint: axis.config.limits
                                           for axis in self.axes})

    def move(self, positions):
        """
        Send set-points, a dict joint -> position (m); return (accepted, reason).

        Rejected, with the reason, unless the driver is ready and every value is finite and
        within its joint's limits; nothing is clamped.
        """
        if self._phase is not _Phase.READY:
            return False, f'motion refused: {self.reason}'
        reason = self.check(positions)
        if reason:
            return False, reason
        by_joint = {axis.config.joint: axis for axis in self.axes}
        try:
            for joint, value in positions.items():
                by_joint[joint].move(float(value))
        except AxisError as error:
            self._trip(str(error), isinstance(error, SendError))
            return False, str(error)
        return True, ''

    # -- the cycle ----------------------------------------------------------------------------

    def step(self, now=None):
        """Supervise and advance both axes; return the (level, message) events of this cycle."""
        if self._phase is _Phase.STOPPED or self.network.bus is None:
            return []
        now = time.monotonic() if now is None else now
        self.stepped_at = time.monotonic()
        self.awake.tick(now)
        events = self._supervise_bus()
        bus_now = self.bus_now
        if self._watch_after is not None and bus_now is not None and bus_now > self._watch_after:
            for axis in self.axes:
                axis.watch_from(bus_now)
            self._watch_after = None
        for axis in self.axes:
            emcy = axis.last_emcy
            was_in_fault = self._phase is _Phase.FAULT
            reason = axis.supervise(bus_now, judge_silence=self._watch_after is None)
            if reason:
                events += self._trip(reason)
            if was_in_fault and axis.last_emcy != emcy:
                # The trip said nothing (the driver was in fault already): this does.
                events.append(('error', f'{axis.config.joint}: drive reported '
                                        f'{axis.last_emcy} (while in fault: {self.fault})'))
            try:
                events += axis.step(now)
                lost = axis.take_lost_reference()
                if lost:
                    events += self._reference_lost(axis, lost)
            except ConfigurationError as error:
                if not self.fatal:
                    self._trip(str(error))
                    self.fatal = str(error)
                    events.append(('fatal', self.fatal))
            except AxisError as error:
                events += self._trip(str(error), isinstance(error, SendError))
        if self._phase is _Phase.BOOTING and all(axis.operational and not axis.busy
                                                 for axis in self.axes):
            target = State.OPERATION_ENABLED if self.enable_after_boot else \
                State.SWITCH_ON_DISABLED
            for axis in self.axes:
                if target is State.OPERATION_ENABLED:
                    axis.enable()
                else:
                    axis.power_target = target
            self._phase = _Phase.ENABLING if self.enable_after_boot else _Phase.CONFIGURED
        # After a recover the drives' states count only once the bus has spoken again, and a
        # rebooted drive's only once its state after the reset was compared with the one before.
        if self._phase is _Phase.ENABLING and self._watch_after is None and all(
                axis.state is State.OPERATION_ENABLED and not axis.restart_check_pending
                for axis in self.axes):
            if self._home_pending:
                self._home_pending = False
                for axis in self.axes:
                    axis.start_homing(now)
                self._phase = _Phase.HOMING
            elif any(axis.unreferenced for axis in self.axes):
                self._phase = _Phase.NOT_HOMED
                events.append(('warning', self.reason))
            else:
                self._phase = _Phase.READY
                events.append(('info', 'drives enabled; ready for motion'))
        if self._phase is _Phase.HOMING and not any(axis.homing for axis in self.axes):
            self._phase = _Phase.READY
            events.append(('info', 'homing done; ready for motion'))
        return events

    def _reference_lost(self, axis, why):
        """Handle an axis that lost its reference in a restart: home it, or wait for ``home``."""
        if axis.config.homing_method in ZEROING_METHODS:
            axis.unreferenced = why
        else:
            self._home_pending = True        # a switch finds the reference again by itself
        return [('warning', f'{axis.config.joint}: {why}')]

    def _supervise_bus(self):
        """Trip when no drive was heard while the master itself ran for heartbeat_timeout."""
        seen = tuple(axis.latest_frame for axis in self.axes)
        if seen != self._frames_seen:
            self._frames_seen = seen
            self._quiet_since = self.awake.awake
        quiet = self.awake.awake - self._quiet_since
        if self._phase in (_Phase.BOOTING, _Phase.STOPPED, _Phase.STOPPING) or not all(
                axis.operational for axis in self.axes):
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

    def _trip(self, reason, interface_failed=False):
        if self._phase in (_Phase.FAULT, _Phase.STOPPING):
            if self._phase is _Phase.STOPPING and not self.fault:
                self.fault = reason           # shown; the stop under way goes on
                return [('error', f'{reason} (while stopping)')]
            return []
        if interface_failed or (self._own_bus and self._bus_dead()):
            reason = (f'the CAN interface {self.config.can_interface}:'
                      f'{self.config.can_channel} failed ({reason})')
        self._phase = _Phase.FAULT
        self.fault = reason
        self.tripped_at = time.time()      # on the bus's clock (python-can stamps frames so)
        for axis in self.axes:
            axis.quick_stop()
        return [('error', f'{reason}; both axes quick-stopped, motion refused until recover')]
