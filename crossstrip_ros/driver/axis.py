"""
One slide drive as the master sees it, cycle by cycle: feedback, supervision, set-points.

canopen does the protocol: the node's NMT master (commands, heartbeat callbacks), its EMCY
consumer and its PDO maps (RPDO1 out, TPDO1 in). Threads: canopen's callbacks run on the
python-can Notifier thread and only store what arrives, under a lock; SDO work (boot and
configuration, mode changes) runs on this axis's own single worker thread, because canopen's
SDO client is not thread-safe and must never block the Notifier; everything else runs in
:meth:`Axis.step`, called periodically by the owner, and never blocks.
"""

from collections import deque
from concurrent.futures import ThreadPoolExecutor
import logging
import math
import threading
import time

import can
import canopen
from crossstrip_ros.cia402 import objects as od
from crossstrip_ros.cia402 import statemachine as sm
from crossstrip_ros.cia402.codes import emcy_text
from crossstrip_ros.cia402.statemachine import decode_state, next_controlword, State
from crossstrip_ros.driver.boot import AxisError, DriveSetup, load_dictionary, \
    NO_HOMING
from crossstrip_ros.driver.callbacks import CallbackGuard
from crossstrip_ros.driver.config import profile_excess
from crossstrip_ros.driver.state import Feedback, HomingPhase
from crossstrip_ros.driver.stopping import After, Ramp, StandstillWatch, Stop, stop_time
from crossstrip_ros.driver.supervision import frame_time, LinkMonitor, ProgressWatch

_LOG = logging.getLogger(__name__)

# Controlwords of profile position mode (enable operation plus mode bits).
_SET_POINT = sm.ENABLE_OPERATION | sm.CW_NEW_SET_POINT | sm.CW_CHANGE_SET_IMMEDIATELY   # 0x3F
_HALT = sm.ENABLE_OPERATION | sm.CW_CHANGE_SET_IMMEDIATELY | sm.CW_HALT                  # 0x12F
_HOLD_SET_POINT = sm.ENABLE_OPERATION | sm.CW_CHANGE_SET_IMMEDIATELY                     # 0x2F
_HOMING_START = sm.ENABLE_OPERATION | sm.CW_HOMING_START                                 # 0x1F
_RESEND_AFTER = 0.1       # s before an unanswered controlword is sent again
FAULT_RESET_PATIENCE = 0.5   # s of fault resets that leave the drive in fault: its cause stays
_VELOCITY_WINDOW = 0.01   # s of feedback the velocity estimate spans (two TPDOs at 5 ms)
_PROGRESS_COUNTS = 5      # counts a slide must move to count as moving
_NMT_NAMES = {od.NMT_BOOT_UP: 'booting (it restarted)', od.NMT_STOPPED: 'stopped',
              od.NMT_PRE_OPERATIONAL_STATE: 'pre-operational'}

__all__ = ['Axis', 'AxisError', 'SendError', 'load_dictionary']


class SendError(AxisError):
    """A frame could not be sent: the CAN interface failed."""


class Axis:
    """
    The master's view of one CiA 402 slide drive.

    Parameters
    ----------
    config : AxisConfig
    master : MasterConfig
    network : canopen.Network
        Connected network the drive is on.
    dictionary : canopen.ObjectDictionary
        The drive's dictionary, loaded by :func:`load_dictionary`.
    sync_count : callable, optional
        Returns how many SYNCs the master has sent (TPDOs on SYNC are judged by it).

    """

    def __init__(self, config, master, network, dictionary, sync_count=lambda: 0):
        self.config = config
        self.master = master
        self.scaling = config.scaling
        self.node = canopen.RemoteNode(config.node_id, dictionary)
        network.add_node(self.node)
        self.node.sdo.RESPONSE_TIMEOUT = master.sdo_timeout
        self.node.sdo.MAX_RETRIES = 1     # canopen counts attempts: 1 = no retry, fail fast
        self._sync_count = sync_count
        self._worker = ThreadPoolExecutor(1, thread_name_prefix=f'sdo-{config.joint}')
        self._lock = threading.Lock()
        self._bootup = threading.Event()
        self._started = threading.Event()
        self._restarted = False
        # Written on the Notifier thread, read under the lock.
        self.link = LinkMonitor()
        self.progress = self._progress_watch()
        self.stalled = ''              # why the slide stopped progressing (until a recover)
        self._statusword = None
        self._position = None
        self._nmt_state = None
        self._emcys = deque()
        self._history = deque()        # (bus time, counts) of the last _VELOCITY_WINDOW
        self._standstill = StandstillWatch(master.feedback_period)
        self.malformed_frames = 0
        self._reset_sent = threading.Event()    # our NMT reset of this boot went out
        self._state_before_boot = None
        self._state_after_boot = None  # the CiA 402 state of the first TPDO after our reset
        self._restart_check = False    # a boot is done; its states are still to be compared
        self._lost_reference = ''
        self._last_arrival = None      # time.monotonic() of the latest frame's arrival
        self.last_emcy = ''
        self.callback_errors = CallbackGuard(config.joint)
        guard = self.callback_errors.wrap
        self.node.nmt.add_heartbeat_callback(guard('heartbeat', self._on_heartbeat))
        self.node.emcy.add_callback(guard('EMCY', self._on_emcy))
        self._tpdo = self.node.tpdo[1]
        self._tpdo.add_callback(guard('TPDO', self._on_tpdo))
        self._rpdo = self.node.rpdo[1]
        # Owned by step() (the owner's thread).
        self.warnings = []
        self.operational = False
        self.power_target = None
        self.homed = config.homing_method == NO_HOMING
        self.unreferenced = ''         # why the axis is not homed and must not home by itself
        self.homing_record = ''        # the last homing: positions before and after
        self._job = None
        self._job_name = ''
        self._controlword = None
        self._controlword_time = 0.0
        self._target = None            # counts of the last set-point sent
        self._pending_target = None    # counts waiting for the handshake
        self._awaiting_ack = False
        self._homing = None            # a HomingPhase while homing
        self._homing_deadline = 0.0
        self._homing_from = None
        self._faulted = False
        self._resetting_since = None   # when fault resets began on a drive still in fault
        self._reset_refused = ''       # why the resets are given up (reported once)
        self._stop = None              # the Stop under way
        self._setup = None             # the DriveSetup of the last boot
        self.quick_stop_no_hold = ''   # why a quick stop of this drive will not hold ('' holds)

    # -- Notifier thread: store only --------------------------------------------------------

    def _on_tpdo(self, pdo):
        if len(pdo.data) * 8 < pdo.length:
            with self._lock:
                self.malformed_frames += 1
            return
        statusword, position = pdo[od.STATUSWORD].raw, pdo[od.POSITION_ACTUAL_VALUE].raw
        arrival = time.monotonic()
        when = frame_time(pdo.timestamp, arrival)
        with self._lock:
            self._last_arrival = arrival
            if self._reset_sent.is_set() and self._state_after_boot is None:
                self._state_after_boot = decode_state(statusword)
            self._statusword, self._position = statusword, position
            self.progress.update(self.scaling.to_meters(position), when,
                                 bool(statusword & sm.SW_SET_POINT_ACKNOWLEDGE))
            self.link.heard(when, feedback=True, syncs=self._sync_count())
            self._standstill.update(position, arrival)
            self._history.append((when, position))
            # Two frames at least, however far apart: late frames must not read as a stop.
            while len(self._history) > 2 and when - self._history[0][0] > _VELOCITY_WINDOW:
                self._history.popleft()

    def _on_heartbeat(self, state):
        arrival = time.monotonic()
        when = frame_time(self.node.nmt.timestamp, arrival)
        with self._lock:
            self._last_arrival = arrival
            self.link.heard(when, heartbeat=True)
            self._nmt_state = state
        if state == od.NMT_BOOT_UP:
            if self.operational or not self._reset_sent.is_set():
                self._restarted = True      # not our reset: the drive restarted by itself
            self._bootup.set()
        elif state == od.NMT_OPERATIONAL:
            self._started.set()

    def _on_emcy(self, error):
        with self._lock:
            self.link.heard(frame_time(error.timestamp, time.monotonic()))
            self._emcys.append((error.code, error.register))

    # -- feedback ---------------------------------------------------------------------------

    @property
    def latest_frame(self):
        """Return the bus time of the drive's latest frame (None before any)."""
        with self._lock:
            return self.link.latest

    def feedback(self, bus_now=None):
        """Return the axis's Feedback; ages are by the bus's clock at ``bus_now``."""
        with self._lock:
            statusword, position = self._statusword, self._position
            history = list(self._history)
            heard = (self.link.feedback, self.link.heartbeat)
        feedback_age, heartbeat_age = (None if t is None or bus_now is None else bus_now - t
                                       for t in heard)
        if position is None:
            return Feedback(statusword, None, None, feedback_age, heartbeat_age)
        velocity = 0.0
        if len(history) >= 2 and history[-1][0] > history[0][0]:
            velocity = ((history[-1][1] - history[0][1]) / (history[-1][0] - history[0][0])
                        / self.scaling.counts_per_meter)
        return Feedback(statusword, self.scaling.to_meters(position), velocity, feedback_age,
                        heartbeat_age)

    @property
    def state(self):
        """Return the drive's CiA 402 state from the last statusword (None before any)."""
        with self._lock:
            statusword = self._statusword
        return None if statusword is None else decode_state(statusword)

    @property
    def statusword(self):
        """Return the last statusword received (None before any)."""
        with self._lock:
            return self._statusword

    # -- SDO jobs (worker thread) -----------------------------------------------------------

    def _submit(self, name, function):
        self._job_name = name
        self._job = self._worker.submit(function)

    def job_result(self):
        """Return None while an SDO job runs, else (name, its exception or None) once."""
        if self._job is None or not self._job.done():
            return None
        job, self._job = self._job, None
        return self._job_name, job.exception()

    @property
    def busy(self):
        """Return True while an SDO job runs."""
        return self._job is not None

    def read_object(self, index, subindex=0):
        """Read an object over SDO on the axis's worker; return a Future of its bytes."""
        return self._worker.submit(self.node.sdo.upload, index, subindex)

    def _warn(self, message):
        if message not in self.warnings:
            self.warnings.append(message)
            _LOG.warning(message)

    def start_boot(self, keep_homing=False):
        """
        Start boot-up and configuration (NMT reset, wait for boot-up, SDO set-up, start).

        With ``keep_homing`` (a recover) the axis stays homed: resetting communication keeps
        the drive's position; only a drive that restarted by itself must be homed again.
        """
        self.operational = False
        self._state_before_boot = self.state
        with self._lock:
            self._state_after_boot = None
            self._reset_sent.clear()
        self._restart_check = False
        self.homed = self.config.homing_method == NO_HOMING or (
            self.homed and keep_homing and not self._restarted)
        self._restarted = False
        self._controlword = None
        self._awaiting_ack = False
        self._homing = None
        self._stop = None
        setup = self._setup = DriveSetup(self.node, self.config, self.master, self._bootup,
                                         self._started, self._warn, self._reset_sent)
        self._submit('boot', setup.run)

    def set_profile(self, config):
        """
        Write ``config``'s motion profile (velocity, accelerations) to the drive, then take it.

        Return the Future of the job: done once the drive holds the new profile and the axis
        moves by it. If a write fails, the old profile is written back and nothing changes
        here (the Future raises). Refused (ValueError) while the drive is not configured or an
        SDO job (a boot) is under way: the boot would write the old profile after it.
        """
        refusal = self.profile_refusal(config)
        if refusal:
            raise ValueError(refusal)
        old = self.config
        new_setup, old_setup = (DriveSetup(self.node, each, self.master, self._bootup,
                                           self._started, self._warn) for each in (config, old))

        def write_and_take():
            try:
                new_setup.write_profile()
            except Exception as error:      # noqa: B902 - any SDO error: back to the old one
                try:
                    old_setup.write_profile()
                except Exception as again:  # noqa: B902
                    raise AxisError(f'{error}; writing the old profile back failed too '
                                    f'({again}): the drive may hold part of the new one until '
                                    f'its next boot') from error
                raise
            self.config = config
            with self._lock:
                self.progress.set_profile(config.velocity, config.acceleration,
                                          config.deceleration)

        return self._worker.submit(write_and_take)

    def profile_refusal(self, config):
        """Return why ``config``'s profile cannot be written now ('' if it can)."""
        if self.busy or not self.operational:
            return (f'{self.config.joint} is not configured yet (booting or silent); set the '
                    f'profile again once driver_state is ready')
        return profile_excess(config, self._setup.maxima)

    def _set_mode(self, mode):
        setup = DriveSetup(self.node, self.config, self.master, self._bootup, self._started,
                           self._warn)
        self._submit(f'mode {mode}', lambda: setup.put(od.MODES_OF_OPERATION, 0, mode,
                                                       'the mode of operation'))

    # -- PDO out ----------------------------------------------------------------------------

    def _send(self, controlword, target=None, now=None):
        target = self._target if target is None else target
        if target is None:
            with self._lock:
                target = self._position or 0
        self._target = target
        self._controlword = controlword
        self._controlword_time = time.monotonic() if now is None else now
        try:
            self._rpdo[od.CONTROLWORD].raw = controlword
            self._rpdo[od.TARGET_POSITION].raw = target
            self._rpdo.transmit()
        except (can.CanError, OSError, RuntimeError, KeyError, ValueError) as error:
            raise SendError(f'{self.config.joint}: sending controlword 0x{controlword:04X} '
                            f'failed: {error}') from None

    def _progress_watch(self):
        config = self.config
        epsilon = _PROGRESS_COUNTS / abs(config.counts_per_meter)
        # Slack: two feedback periods, and half a second for what a real drive adds before a
        # slide moves (brake release, jerk-limited starts, settling).
        slack = 2.0 * self.master.feedback_period + 0.5
        return ProgressWatch(config.velocity, config.acceleration, config.deceleration,
                             epsilon, slack)

    def move(self, position):
        """Send a new set-point (m) now, or as soon as the previous one is acknowledged."""
        counts = self.scaling.to_counts(position)
        if self._stop is not None and self._stop.after is After.HOLD:
            # A new set-point ends the braking: it goes out with the halt bit cleared.
            self._stop, self._awaiting_ack, self._pending_target = None, False, None
        if self._awaiting_ack:
            self._pending_target = counts
        else:
            self._awaiting_ack = True
            self._watch(counts)
            self._send(_SET_POINT, counts)

    def _watch(self, counts):
        # Watched from when it goes out: a set-point queued behind the handshake of the one
        # before is not yet the drive's, and that one's acknowledgement is not its own.
        with self._lock:
            self.progress.set_point(self.scaling.to_meters(counts))

    def disable(self):
        """Send disable voltage (controlword 0) if the drive is configured; never raises."""
        self._stop = None
        if self.operational:
            try:
                self._send(sm.DISABLE_VOLTAGE)
            except AxisError as error:
                _LOG.error('%s', error)

    def nmt_command(self, code):
        """Send an NMT command to the drive (e.g. pre-operational at shutdown)."""
        self.node.nmt.send_command(code)

    def heard_within(self, seconds):
        """Return True if a frame from the drive arrived in the last ``seconds`` (our clock)."""
        with self._lock:
            arrival = self._last_arrival
        return arrival is not None and time.monotonic() - arrival <= seconds

    def link_alive(self, bus_now):
        """Return True if the drive is configured, NMT operational, heard and feeding back."""
        with self._lock:
            heartbeat_silence, feedback_silence = self.link.silence(bus_now)
            heard = self.link.heartbeat is not None and self.link.feedback is not None
            nmt_state = self._nmt_state
        return (self.operational and not self._restarted and nmt_state == od.NMT_OPERATIONAL
                and heard and heartbeat_silence <= self.master.heartbeat_timeout
                and feedback_silence <= self.master.stale_timeout)

    def watch_from(self, bus_now):
        """Restart the heartbeat and feedback supervision at bus time ``bus_now``."""
        with self._lock:
            self.link.restart(bus_now, self._sync_count())

    def forgive_faults(self):
        """Let the fault the drive shows now pass (a recover resets it); a new one trips."""
        self._faulted = True
        self._resetting_since = None
        self._reset_refused = ''
        self.stalled = ''

    def _forget_motion(self):
        """Every stop: no set-point is watched or pending, so the next is judged afresh."""
        with self._lock:
            self.progress.clear()
        self._pending_target = None
        self._awaiting_ack = False

    def _new_stop(self, ramp, after, now):
        config = self.config
        feedback = self.feedback()
        speed = max(config.velocity, abs(feedback.velocity or 0.0))
        deceleration = config.deceleration if ramp is Ramp.PROFILE else \
            config.quick_stop_deceleration
        return Stop(ramp, after, now,
                    now + stop_time(speed, deceleration, self.master.feedback_period),
                    feedback.position)

    def quick_stop(self, now=None):
        """
        Command a quick stop at once; never raises.

        The drive ramps down and holds where its option code lets it. A disable already
        under way still follows at standstill.
        """
        now = time.monotonic() if now is None else now
        self._forget_motion()
        self.power_target = State.QUICK_STOP_ACTIVE
        self._homing = None
        if self._stop is None or self._stop.after is not After.DISABLE:
            self._stop = None
        if self.operational and self.state is State.OPERATION_ENABLED:
            try:
                self._send(sm.QUICK_STOP, now=now)
            except AxisError as error:
                _LOG.error('%s', error)       # step() keeps resending it

    def brake_to_hold(self, now):
        """
        Brake on the profile deceleration (the halt bit) and hold where the slide stops.

        For cancel, abort and an empty trajectory. Return False when there is nothing to
        brake (the axis is not operation enabled under a motion command).
        """
        self._forget_motion()
        if not self.operational or self._homing is not None or \
                self.power_target is not State.OPERATION_ENABLED or \
                self.state is not State.OPERATION_ENABLED:
            return False
        self._stop = self._new_stop(Ramp.PROFILE, After.HOLD, now)
        self._send(_HALT, now=now)
        return True

    def stop_and_disable(self, now):
        """
        Quick-stop, then disable once the slide stands still (or its stop is late).

        For enable false, lifecycle deactivate, cleanup and shutdown, and the signals. A drive
        in fault (or its reaction) is left to it: it stops by itself, and a fault is never
        reset unasked.
        """
        self._forget_motion()
        self._homing = None
        state = self.state
        if not self.operational or state in (State.FAULT, State.FAULT_REACTION_ACTIVE):
            self.power_target = None if state in (State.FAULT, State.FAULT_REACTION_ACTIVE) \
                else State.SWITCH_ON_DISABLED
            self._stop = None
            return
        if state in (State.OPERATION_ENABLED, State.QUICK_STOP_ACTIVE):
            if self._stop is None or self._stop.after is not After.DISABLE:
                self._stop = self._new_stop(Ramp.QUICK_STOP, After.DISABLE, now)
            self.power_target = State.QUICK_STOP_ACTIVE
            if state is State.OPERATION_ENABLED:
                try:
                    self._send(sm.QUICK_STOP, now=now)
                except AxisError as error:
                    _LOG.error('%s', error)     # step() keeps resending it
        else:
            self._stop = None                   # no torque: nothing is braking
            self.power_target = State.SWITCH_ON_DISABLED

    def enable(self):
        """Aim for operation enabled; the next set-point is judged from scratch."""
        self._forget_motion()
        self._stop = None
        self.power_target = State.OPERATION_ENABLED

    @property
    def stopping(self):
        """Return True while a stop waits for standstill."""
        return self._stop is not None

    @property
    def stop_deadline(self):
        """Return when the stop under way is late (monotonic s), or None."""
        return None if self._stop is None else self._stop.deadline

    def standstill(self, since):
        """Return True if the slide has stood still since ``since`` (monotonic s)."""
        with self._lock:
            statusword = self._statusword
            still = self._standstill.still(since)
        state = None if statusword is None else decode_state(statusword)
        if state is State.QUICK_STOP_ACTIVE and statusword & sm.SW_TARGET_REACHED:
            return True                              # the drive's own word
        if state in (State.SWITCH_ON_DISABLED, State.READY_TO_SWITCH_ON, State.SWITCHED_ON,
                     State.FAULT):
            return True          # the drive ended its stop itself (option codes 1-4), a fault
        return still

    def start_homing(self, now):
        """Begin the configured homing (mode 6); progress is made in step()."""
        if self.config.homing_method == NO_HOMING:
            return                    # absolute position: nothing to home
        with self._lock:
            self.progress.clear()
        self.homed = False
        self._homing = HomingPhase.SET_MODE
        self._homing_deadline = now + self.master.homing_timeout
        self._homing_from = self.feedback().position
        self._set_mode(od.HOMING_MODE)

    @property
    def homing(self):
        """Return True while homing runs."""
        return self._homing is not None

    # -- the cycle --------------------------------------------------------------------------

    def supervise(self, bus_now, judge_silence=True):
        """
        Return a fault description if the drive is faulted, silent or stale, else None.

        Without ``judge_silence`` (a recover waiting for the bus to speak again) heartbeat and
        feedback silence are not judged.
        """
        with self._lock:
            emcys = list(self._emcys)
            self._emcys.clear()
            heartbeat_silence, feedback_silence = self.link.silence(bus_now)
            unanswered = self.link.unanswered_syncs(self._sync_count())
            statusword, nmt_state = self._statusword, self._nmt_state
            stalled = self.progress.stalled(self.link.feedback) \
                if self.link.feedback is not None else ''
        fault = None
        for code, register in emcys:
            text = emcy_text(code, register)
            if code != 0:
                self.last_emcy = text
                fault = fault or f'{self.config.joint}: drive reported {text}'
        if not self.operational:
            return fault
        refused, self._reset_refused = self._reset_refused, ''
        if refused:
            return fault or refused
        joint, master = self.config.joint, self.master
        if not judge_silence:
            heartbeat_silence = feedback_silence = unanswered = 0
        if heartbeat_silence > master.heartbeat_timeout:
            return fault or (f'{joint}: heartbeat lost (none for {heartbeat_silence:.3f} s '
                             f'by the bus; timeout {master.heartbeat_timeout} s)')
        if master.feedback_sync:
            allowed = max(2, math.ceil(master.stale_timeout / master.feedback_period))
            if unanswered > allowed:
                return fault or (f'{joint}: feedback stale (no TPDO answered the last '
                                 f'{unanswered} SYNCs; {allowed} allowed)')
        elif feedback_silence > master.stale_timeout:
            return fault or (f'{joint}: feedback stale (no TPDO for {feedback_silence:.3f} s '
                             f'by the bus; timeout {master.stale_timeout} s)')
        if nmt_state is not None and nmt_state != od.NMT_OPERATIONAL:
            return fault or (f'{joint}: the drive left NMT operational: '
                             f'{_NMT_NAMES.get(nmt_state, hex(nmt_state))}')
        # A fault without its EMCY (lost, or a drive that sends none) shows in the statusword;
        # only its rising edge trips, so a recover can reset a fault that is still there.
        faulted = statusword is not None and bool(statusword & sm.SW_FAULT)
        rising, self._faulted = faulted and not self._faulted, faulted
        if rising:
            return fault or f'{joint}: drive in fault (statusword 0x{statusword:04X})'
        if stalled and self.power_target is State.OPERATION_ENABLED and self._homing is None:
            self.stalled = stalled
            return fault or f'no progress on {joint}: {stalled}'
        return fault

    def step(self, now):
        """Do this cycle's part of the work; return a list of (level, message) events."""
        events = []
        result = self.job_result()
        if result is not None:
            name, error = result
            if isinstance(error, AxisError):
                raise error
            if error is not None:
                raise AxisError(f'{self.config.joint}: {name} failed: '
                                f'{type(error).__name__}: {error}')
            if name == 'boot':
                self.operational = True
                self.quick_stop_no_hold = self._setup.quick_stop_no_hold
                with self._lock:          # supervision starts with the drive's first frames
                    self.link.restart(self.link.latest, self._sync_count())
                if self._restarted and self.homed and self.config.homing_method != NO_HOMING:
                    # It restarted by itself before our reset came: its reference is lost.
                    self.homed = False
                    self._lost_reference = ('the drive restarted by itself (its position '
                                            'reference is lost)')
                self._restarted = False
                self._restart_check = True
                events.append(('info', f'{self.config.joint}: drive node '
                                       f'{self.config.node_id} configured and started'))
            elif self._homing is HomingPhase.SET_MODE:
                self._homing = HomingPhase.START
            elif self._homing is HomingPhase.RESTORE_MODE:
                self._homing = None
                self.homed = True
                self.unreferenced = ''
                self.homing_record = self._describe_homing()
                events.append(('info', self.homing_record))
        if not self.operational or self.busy:
            return events
        self._compare_states_across_boot()
        state = self.state
        statusword = self.statusword or 0
        if self._homing in (HomingPhase.START, HomingPhase.RUNNING):
            events += self._step_homing(now, state, statusword)
        elif self.power_target is not None:
            if self._stop is not None:
                events += self._step_stop(now, state)
            self._step_power(now, state)
            if state is State.OPERATION_ENABLED and self.power_target is State.OPERATION_ENABLED:
                self._step_set_point(now, statusword)
        return events

    @property
    def restart_check_pending(self):
        """Return True while the state after a boot is not yet compared with the one before."""
        return self._restart_check

    def _compare_states_across_boot(self):
        """
        Tell a drive that restarted from one whose communication we reset.

        NMT reset communication leaves the CiA 402 power state as it was; a drive that lost
        power comes back in switch on disabled. So an axis that was switched on (or quick
        stopped, or faulted) before our reset and is switch on disabled after it restarted by
        itself -- even when its own boot-up message went by unseen -- and lost its reference.
        """
        with self._lock:
            after = self._state_after_boot
        if not self._restart_check or after is None:
            return
        self._restart_check = False
        before = self._state_before_boot
        powered = (State.READY_TO_SWITCH_ON, State.SWITCHED_ON, State.OPERATION_ENABLED,
                   State.QUICK_STOP_ACTIVE, State.FAULT_REACTION_ACTIVE, State.FAULT)
        if before in powered and after in (State.SWITCH_ON_DISABLED,
                                           State.NOT_READY_TO_SWITCH_ON) \
                and self.homed and self.config.homing_method != NO_HOMING:
            self.homed = False
            self._lost_reference = (f'the drive restarted by itself ({before.value} before our '
                                    f'reset, {after.value} after it): its position reference '
                                    f'is lost')

    def take_lost_reference(self):
        """Return (once) why the axis lost its position reference in a restart, or ''."""
        lost, self._lost_reference = self._lost_reference, ''
        return lost

    def _describe_homing(self):
        after = self.feedback().position
        before = 'unknown' if self._homing_from is None else f'{self._homing_from * 1e3:.3f} mm'
        return (f'{self.config.joint}: homed with method {self.config.homing_method}: the '
                f'position read {before} before and {after * 1e3:.3f} mm after')

    def _step_power(self, now, state):
        controlword = next_controlword(state, self.power_target)
        self._judge_fault_resets(now, state, controlword)
        if controlword is None:
            return
        if controlword == sm.FAULT_RESET and (self._controlword or 0) & sm.CW_FAULT_RESET:
            controlword = sm.DISABLE_VOLTAGE        # fault reset acts on a rising edge
        if controlword == sm.ENABLE_OPERATION:
            controlword = _HOLD_SET_POINT           # enable without a new set-point
            with self._lock:
                position = self._position
            self._target = position                 # hold where the slide is
        if controlword != self._controlword or now - self._controlword_time > _RESEND_AFTER:
            self._send(controlword, now=now)

    def _judge_fault_resets(self, now, state, controlword):
        """
        Give up resetting a fault that stays (a broken encoder): say why, once, and stop.

        A drive whose fault's cause persists may stay in fault without a word; without this,
        a recover would wait for it until its service timeout.
        """
        if state is not State.FAULT or controlword != sm.FAULT_RESET:
            self._resetting_since = None
            return
        if self._resetting_since is None:
            self._resetting_since = now
        elif now - self._resetting_since > FAULT_RESET_PATIENCE and not self._reset_refused:
            self._reset_refused = (
                f'{self.config.joint}: the drive stays in fault after '
                f'{now - self._resetting_since:.1f} s of fault resets: its cause persists'
                f' (last heard: {self.last_emcy or "no EMCY"}); remove the cause')
            self._resetting_since = now

    def _step_stop(self, now, state):
        """Follow the stop under way: at standstill (or once late) hold or disable."""
        stop = self._stop
        if stop.after is After.HOLD and state is not State.OPERATION_ENABLED:
            self._stop = None                # a quick stop or a fault took over
            return []
        standstill = self.standstill(stop.started)
        if not standstill and not stop.late(now):
            if stop.after is After.HOLD and self._controlword != _HALT and \
                    now - self._controlword_time > _RESEND_AFTER:
                self._send(_HALT, now=now)
            return []
        self._stop = None
        events = []
        joint = self.config.joint
        position = self.feedback().position
        travelled = '' if position is None or stop.position is None else \
            f' after {abs(position - stop.position) * 1e3:.3f} mm'
        if not standstill:
            allowed = stop.deadline - stop.started
            events.append(('warning', f'{joint}: not at standstill {now - stop.started:.3f} s '
                                      f'after the {stop.ramp.value} ({allowed:.3f} s allowed); '
                                      f'{"holding" if stop.after is After.HOLD else "disabling"}'
                                      f' anyway'))
        if stop.after is After.HOLD:
            with self._lock:
                counts = self._position
            if counts is not None:
                # Released from the halt on a set-point where the slide stands: it holds there.
                with self._lock:
                    self.progress.clear()
                self._awaiting_ack = True
                self._send(_SET_POINT, counts, now)
            events.append(('info', f'{joint}: braked on the {stop.ramp.value}{travelled}; '
                                   f'holding'))
        else:
            self.power_target = State.SWITCH_ON_DISABLED
            events.append(('info', f'{joint}: stopped ({stop.ramp.value}){travelled}; '
                                   f'disabling'))
        return events

    def _step_set_point(self, now, statusword):
        acknowledged = statusword & sm.SW_SET_POINT_ACKNOWLEDGE
        if self._awaiting_ack and self._controlword == _SET_POINT and acknowledged:
            self._send(_HOLD_SET_POINT, now=now)
        elif self._awaiting_ack and self._controlword == _HOLD_SET_POINT and not acknowledged:
            self._awaiting_ack = False
            if self._pending_target is not None:
                target, self._pending_target = self._pending_target, None
                self._awaiting_ack = True
                self._watch(target)
                self._send(_SET_POINT, target, now)
        elif self._awaiting_ack and now - self._controlword_time > _RESEND_AFTER:
            self._send(self._controlword, now=now)

    def _step_homing(self, now, state, statusword):
        joint = self.config.joint
        if now > self._homing_deadline:
            self._homing = None
            raise AxisError(f'{joint}: homing did not finish within '
                            f'{self.master.homing_timeout} s')
        if state is not State.OPERATION_ENABLED:
            self._step_power(now, state)
            return []
        if self._homing is HomingPhase.START:
            if self._controlword != _HOLD_SET_POINT:
                self._send(_HOLD_SET_POINT, now=now)      # bit 4 low first: homing starts on
            else:                                         # its rising edge
                self._send(_HOMING_START, now=now)
                self._homing = HomingPhase.RUNNING
            return []
        if statusword & sm.SW_HOMING_ERROR:
            self._homing = None
            raise AxisError(f'{joint}: the drive reported a homing error '
                            f'(statusword 0x{statusword:04X})')
        if statusword & sm.SW_HOMING_ATTAINED and statusword & sm.SW_TARGET_REACHED:
            with self._lock:
                position = self._position
            self._send(_HOLD_SET_POINT, position, now)
            self._homing = HomingPhase.RESTORE_MODE
            self._set_mode(od.PROFILE_POSITION_MODE)
        return []

    def close(self):
        """Stop the SDO worker (after the owner stopped the drive)."""
        self._worker.shutdown(wait=True, cancel_futures=True)
