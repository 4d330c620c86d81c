"""
The CiA 402 master for the two slides: one CAN bus, a heartbeat, and a step function.

:class:`SlideMaster` owns the canopen network and the axes. Its commands (enable, home, halt,
recover, move) return at once with (accepted, reason); the work happens in :meth:`step`, which
the owner calls periodically (the driver node from a timer) and which never blocks.
"""

import logging
import time

import canopen
from crossstrip_ros.canbus import BusError, open_bus
from crossstrip_ros.cia402.statemachine import State
from crossstrip_ros.driver.axis import Axis, AxisError, load_dictionary, SendError
from crossstrip_ros.driver.boot import ConfigurationError, NO_HOMING, ZEROING_METHODS
from crossstrip_ros.driver.can_log import CanLog
from crossstrip_ros.driver.commands import limit_violation
from crossstrip_ros.driver.master_bus import BusWatch, MasterBus
from crossstrip_ros.driver.master_faults import MasterFaults
from crossstrip_ros.driver.master_nmt import MasterNmt
from crossstrip_ros.driver.master_shutdown import MasterShutdown, ShutdownReport
from crossstrip_ros.driver.state import DriverState, MasterPhase
from crossstrip_ros.driver.supervision import AwakeClock, bus_clock_late, BusClock

_LOG = logging.getLogger(__name__)

NOTIFIER_CYCLE = 0.05      # s: see SlideMaster.__init__

__all__ = ['BusError', 'BusWatch', 'ShutdownReport', 'SlideMaster', 'open_bus']


_PUBLIC = {MasterPhase.BOOTING: DriverState.STARTING, MasterPhase.CONFIGURED: DriverState.HALTED,
           MasterPhase.ENABLING: DriverState.STARTING,
           MasterPhase.HOMING: DriverState.HOMING, MasterPhase.READY: DriverState.READY,
           MasterPhase.DISABLED: DriverState.HALTED, MasterPhase.HALTED: DriverState.HALTED,
           MasterPhase.NOT_HOMED: DriverState.HALTED,
           MasterPhase.FAULT: DriverState.FAULT, MasterPhase.STOPPING: DriverState.HALTED,
           MasterPhase.STOPPED: DriverState.STOPPED}


class SlideMaster(MasterFaults, MasterNmt, MasterBus, MasterShutdown):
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
        # canopen's receive thread waits this long per turn (its default 1 s): every disconnect,
        # the shutdown's and a recover's reopening of a failed interface, waits up to it.
        self.network.NOTIFIER_CYCLE = NOTIFIER_CYCLE
        self.bus_watch = BusWatch()
        self.network.listeners.append(self.bus_watch)
        self.can_log = CanLog(config.can_log) if config.can_log else None
        if self.can_log is not None:
            self.network.listeners.append(self.can_log)
        self._connect()
        self.heartbeat = self.sync = None
        self.axes = []
        try:
            # One clock for the drives of this bus: a gap of the whole bus is no drive's silence.
            bus_clock = BusClock(bus_clock_late(config.feedback_period))
            for axis, dictionary in zip(config.axes, dictionaries):
                self.axes.append(Axis(axis, config, self.network, dictionary, self._syncs_sent,
                                      bus_clock))
        except Exception:
            self._disconnect()
            raise
        self._phase = MasterPhase.BOOTING
        self.fault = ''
        self._also_reported = set()    # errors reported while the fault in force held
        self.tripped_at = None
        self.fatal = ''                # a configuration that does not fit the drives
        self.cycle_failure = ''        # why the control cycle failed closed (for good)
        self._shutdown_problems = []   # what went wrong in the shutdown stop
        self._shutdown_bound = self._disable_sent_at = None
        self._homes = any(axis.homing_method != NO_HOMING for axis in config.axes)
        self._home_pending = home_on_start and self._homes
        if unclean_stop and any(a.config.homing_method in ZEROING_METHODS for a in self.axes):
            # Homing where the slides stand now would shift the joint frame without a word.
            self._home_pending = False
            for axis in self.axes:
                if axis.config.homing_method in ZEROING_METHODS:
                    axis.unreferenced = f'{unclean_stop}: the slides may have moved since'
        self.awake = AwakeClock()
        self.stepped_at = time.monotonic()    # when step() last completed (the heartbeat checks)
        self.cycle_stall_timeout = config.cycle_stall_timeout    # the node's rate may change
        self._frames_seen = None       # the drives' latest frame times at the last step
        self._quiet_since = 0.0        # awake time of the last step that saw a new frame
        self._watch_after = None       # after a recover: the bus time silence is judged after
        self._boot_returns_to = None   # after an NMT reset by ~/nmt: the phase to return to
        self._start_senders()

    # -- state --------------------------------------------------------------------------------

    @property
    def state(self):
        """Return the DriverState."""
        return _PUBLIC[self._phase]

    @property
    def reason(self):
        """Return why the driver is in its state, in words ('ready' when ready)."""
        if self._phase is MasterPhase.FAULT:
            return f'fault: {self.fault}' + ('' if self.cycle_failure else '; call recover')
        if self._phase is MasterPhase.NOT_HOMED:
            lost = '; '.join(f'{a.config.joint}: {a.unreferenced}' for a in self.axes
                             if a.unreferenced)
            zeroing = sorted({a.config.homing_method for a in self.axes if a.unreferenced
                              and a.config.homing_method in ZEROING_METHODS})
            said = f' (homing method {zeroing[0]} zeroes the current position)' \
                if len(zeroing) == 1 else ''
            return f'not homed ({lost}); check where the slides stand, then call home{said}'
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

    def start(self):
        """Boot and configure every drive (the rest follows in step())."""
        self._phase = MasterPhase.BOOTING
        self._boot_returns_to = None
        self.fault = ''
        self.tripped_at = None
        self.fatal = ''                # a configuration that does not fit the drives
        for axis in self.axes:
            axis.power_target = None
            axis.start_boot()

    # -- commands (return at once) ------------------------------------------------------------

    def enable(self, on):
        """
        Enable (operation enabled) or disable (switch on disabled) both drives.

        Disabling is a controlled stop: quick stop, then disable at standstill (a drive in
        fault stays so; the other is disabled all the same).
        """
        verb = 'enable' if on else 'disable'
        if self._phase in (MasterPhase.STOPPED, MasterPhase.STOPPING) or (
                on and self._phase is MasterPhase.FAULT):
            return False, f'cannot {verb}: {self.reason}'
        if self._phase is MasterPhase.BOOTING:
            return False, f'cannot {verb} yet: {self.reason}'
        now = time.monotonic()
        if not on:
            self._interrupt_homing('enable false')
        for axis in self.axes:
            if on:
                axis.enable()
            else:
                axis.stop_and_disable(now)
        if self._phase is not MasterPhase.FAULT:
            self._phase = MasterPhase.ENABLING if on else MasterPhase.DISABLED
        return True, 'enabling' if on else 'disabling at standstill'

    def fail_closed(self, reason):
        """
        Stop supervising for good: the control cycle failed (its steps raise).

        Our heartbeat is withheld from now on, so the drives' consumers fault them (their
        fault reaction, set at configure, brakes them); a quick stop goes out to each at once
        where it can; the driver reports the fault and refuses everything but a stop until
        it is started again. Return the events.
        """
        self.cycle_failure = reason
        said = (f'{reason}: our heartbeat is withheld, the drives fault on their heartbeat '
                f'consumer; start the driver again')
        if self._phase is MasterPhase.FAULT:
            self.fault = said
            for axis in self.axes:
                axis.quick_stop()
            return [('error', f'{said}; both axes quick-stopped')]
        return self._trip(said)

    def stop_motion(self):
        """
        Brake both axes on their profile deceleration and hold where they stop.

        What cancel and abort of a goal and an empty joint_trajectory ask for; the driver stays
        ready (the next command is judged from scratch). Answered at once; the hold follows at
        standstill in :meth:`step`.
        """
        if self._phase is not MasterPhase.READY:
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

    @property
    def coasting_reactions(self):
        """Return the drives' own reactions that do not brake, in words ('' when all do)."""
        return '; '.join(note for axis in self.axes for note in axis.reaction_notes)

    def home(self):
        """Run the configured homing on both axes."""
        if not self._homes:
            return False, 'no homing configured (homing_method 0: absolute positions)'
        # Not while halted: a halt holds until enable or recover, so a home call that reaches
        # us after it (one sent before it, say) starts no motion.
        if self._phase not in (MasterPhase.READY, MasterPhase.DISABLED, MasterPhase.CONFIGURED,
                               MasterPhase.ENABLING, MasterPhase.NOT_HOMED):
            return False, f'cannot home: {self.reason}'
        shifts = self._zeroing_shifts()
        self._home_pending = True
        for axis in self.axes:
            axis.enable()
        self._phase = MasterPhase.ENABLING
        return True, '; '.join(['homing'] + shifts)

    def _interrupt_homing(self, by):
        """
        End a homing under way or due: its axes not yet homed wait for ``home``.

        Enable after the stop leaves them not homed with the reason, instead of homing by
        itself (motion nobody asked for after a stop) or reporting ready in a frame no homing
        has set.
        """
        if not (self._home_pending or any(axis.homing for axis in self.axes)):
            return
        self._home_pending = False
        for axis in self.axes:
            if not axis.homed:
                axis.unreferenced = f'its homing was interrupted by {by}'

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
            if abs(shift) < 0.5 / abs(axis.config.counts_per_meter):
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
        if self._phase in (MasterPhase.STOPPED, MasterPhase.STOPPING):
            return False, f'the driver is {self.reason}'
        now = time.monotonic()
        self._interrupt_homing('a halt')
        for axis in self.axes:
            axis.quick_stop(now)
        if self._phase is not MasterPhase.FAULT:
            self._phase = MasterPhase.HALTED
        return True, 'quick stop on both axes'

    def set_profile(self, axes):
        """
        Write the motion profiles of ``axes`` (AxisConfigs, in axis order) to the drives.

        Return the writes under way, a :class:`~crossstrip_ros.driver.axis_jobs.ProfileWrite`
        per axis: each axis takes its new profile once its drive holds it (``done``). Raise
        ValueError, with nothing written, while a drive is not configured (booting, silent) or
        where a profile exceeds the drive's maxima.
        """
        for axis, config in zip(self.axes, axes):
            refusal = axis.profile_refusal(config)
            if refusal:
                raise ValueError(refusal)
        return [axis.set_profile(config) for axis, config in zip(self.axes, axes)]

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
        if self._phase is not MasterPhase.READY:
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
        if self._phase is MasterPhase.STOPPED or self.network.bus is None:
            return []
        now = time.monotonic() if now is None else now
        self.awake.tick(now)
        for axis in self.axes:
            axis.refresh()
        events = self._supervise_bus()
        bus_now = self.bus_now
        if self._watch_after is not None and bus_now is not None and bus_now > self._watch_after:
            for axis in self.axes:
                axis.watch_from(bus_now)
            self._watch_after = None
        for axis in self.axes:
            emcy = axis.last_emcy
            was_in_fault = self._phase is MasterPhase.FAULT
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
            except SendError as error:
                events += self._trip(str(error), True)
            except AxisError as error:
                events += self._trip(str(error)) or self._report_in_fault(str(error))
        booted = self._phase is MasterPhase.BOOTING and all(
            axis.operational and not axis.busy for axis in self.axes)
        if booted and self._boot_returns_to is not None:
            # An NMT reset by ~/nmt is done: disabled (or configured) again, as before it.
            for axis in self.axes:
                axis.power_target = State.SWITCH_ON_DISABLED
            self._phase, self._boot_returns_to = self._boot_returns_to, None
            events.append(('info', f'drives configured again; {self.reason}'))
        elif booted:
            target = State.OPERATION_ENABLED if self.enable_after_boot else \
                State.SWITCH_ON_DISABLED
            for axis in self.axes:
                if target is State.OPERATION_ENABLED:
                    axis.enable()
                else:
                    axis.power_target = target
            self._phase = MasterPhase.ENABLING if self.enable_after_boot \
                else MasterPhase.CONFIGURED
        # After a recover the drives' states count only once the bus has spoken again, and a
        # rebooted drive's only once its state after the reset was compared with the one before.
        if self._phase is MasterPhase.ENABLING and self._watch_after is None and all(
                axis.state is State.OPERATION_ENABLED and not axis.restart_check_pending
                for axis in self.axes):
            if self._home_pending:
                self._home_pending = False
                for axis in self.axes:
                    axis.start_homing(now)
                self._phase = MasterPhase.HOMING
            elif any(axis.unreferenced for axis in self.axes):
                self._phase = MasterPhase.NOT_HOMED
                events.append(('warning', self.reason))
            else:
                self._phase = MasterPhase.READY
                events.append(('info', 'drives enabled; ready for motion'))
        if self._phase is MasterPhase.HOMING and not any(axis.homing for axis in self.axes):
            self._phase = MasterPhase.READY
            events.append(('info', 'homing done; ready for motion'))
        for axis in self.axes:
            events += axis.unreadable_report(now)
        # Liveness is the last step that completed: one that raised did not supervise.
        self.stepped_at = time.monotonic()
        return events
