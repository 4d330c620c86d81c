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
import threading
import time

import can
import canopen
from crossstrip_ros.cia402 import objects as od, statemachine as sm
from crossstrip_ros.cia402.statemachine import decode_state, next_controlword, State
from crossstrip_ros.driver.axis_homing import AxisHoming
from crossstrip_ros.driver.axis_stops import AxisStops
from crossstrip_ros.driver.axis_supervision import AxisSupervision
from crossstrip_ros.driver.axis_words import _HOLD_SET_POINT, _LOG, _RESEND_AFTER, \
    FAULT_RESET_PATIENCE
from crossstrip_ros.driver.boot import AxisError, DriveSetup, load_dictionary, NO_HOMING
from crossstrip_ros.driver.callbacks import CallbackGuard
from crossstrip_ros.driver.config import profile_excess
from crossstrip_ros.driver.handshakes import SetPointHandshake
from crossstrip_ros.driver.state import Feedback
from crossstrip_ros.driver.stopping import After, StandstillWatch
from crossstrip_ros.driver.supervision import frame_time, LinkMonitor
from crossstrip_ros.driver.velocity import VelocityEstimate

__all__ = ['Axis', 'AxisError', 'FAULT_RESET_PATIENCE', 'SendError', 'load_dictionary']


class SendError(AxisError):
    """A frame could not be sent: the CAN interface failed."""


class Axis(AxisStops, AxisHoming, AxisSupervision):
    """
    The master's view of one CiA 402 slide drive.

    Its parts, each a module of its own: the stops (axis_stops), the homing (axis_homing) and
    the supervision (axis_supervision); the controlwords and times all share (axis_words);
    the set-point handshake and the homing procedure, as state machines (handshakes).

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

    def __init__(self, config, master, network, dictionary, sync_count, bus_clock):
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
        self._closing = threading.Event()     # close(): a boot under way gives up
        self._restarted = False
        # Written on the Notifier thread, read under the lock; by the clock of the master's bus,
        # shared by its axes (silences of the whole bus cut short).
        self.link = LinkMonitor()
        self._bus_clock = bus_clock
        self.progress = self._progress_watch()
        self.stalled = ''              # why the slide stopped progressing (until a recover)
        self._statusword = None
        self._position = None
        self._nmt_state = None
        self._emcys = deque()
        self._velocity = VelocityEstimate()     # counts/s, from the TPDOs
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
        self._set_point = SetPointHandshake()
        self._homing = None            # the HomingProcedure under way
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
            self.link.heard(self._bus_clock.at(when), feedback=True, syncs=self._sync_count())
            self._standstill.update(position, arrival)
            self._velocity.add(when, position)

    def _on_heartbeat(self, state):
        arrival = time.monotonic()
        when = frame_time(self.node.nmt.timestamp, arrival)
        with self._lock:
            self._last_arrival = arrival
            self.link.heard(self._bus_clock.at(when), heartbeat=True)
            self._nmt_state = state
        if state == od.NMT_BOOT_UP:
            if self.operational or not self._reset_sent.is_set():
                self._restarted = True      # not our reset: the drive restarted by itself
            self._bootup.set()
        elif state == od.NMT_OPERATIONAL:
            self._started.set()

    def _on_emcy(self, error):
        with self._lock:
            self.link.heard(self._bus_clock.at(frame_time(error.timestamp, time.monotonic())))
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
            counts_per_second = self._velocity.velocity()
            heard = (self.link.feedback, self.link.heartbeat)
        feedback_age, heartbeat_age = (None if t is None or bus_now is None else bus_now - t
                                       for t in heard)
        if position is None:
            return Feedback(statusword, None, None, feedback_age, heartbeat_age)
        velocity = counts_per_second / self.scaling.counts_per_meter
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
        self._set_point.clear()
        self._homing = None
        self._stop = None
        setup = self._setup = DriveSetup(self.node, self.config, self.master, self._bootup,
                                         self._started, self._warn, self._reset_sent,
                                         self._closing)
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

    def move(self, position):
        """Send a new set-point (m) now, or as soon as the previous one is acknowledged."""
        counts = self.scaling.to_counts(position)
        if self._stop is not None and self._stop.after is After.HOLD:
            # A new set-point ends the braking: it goes out with the halt bit cleared.
            self._stop = None
            self._set_point.clear()
        self._follow(self._set_point.offer(counts))

    def _follow(self, send, now=None):
        # Send what the set-point handshake asks for (nothing when it says None).
        if send is None:
            return
        if send.new_set_point:
            self._watch(send.target)
        self._send(send.controlword, send.target, now)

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

    def enable(self):
        """Aim for operation enabled; the next set-point is judged from scratch."""
        self._forget_motion()
        self._stop = None
        self.power_target = State.OPERATION_ENABLED

    # -- the cycle --------------------------------------------------------------------------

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
            elif self._homing is not None and self._homing.mode_taken():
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
        if self._homing is not None and self._homing.in_homing_mode:
            self._step_homing(now, state, statusword)
        elif self.power_target is not None:
            if self._stop is not None:
                events += self._step_stop(now, state)
            self._step_power(now, state)
            if state is State.OPERATION_ENABLED and self.power_target is State.OPERATION_ENABLED:
                self._step_set_point(now, statusword)
        return events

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

    def _step_set_point(self, now, statusword):
        acknowledged = bool(statusword & sm.SW_SET_POINT_ACKNOWLEDGE)
        self._follow(self._set_point.step(acknowledged, now - self._controlword_time), now)

    def close(self):
        """Stop the SDO worker (after the owner stopped the drive); a boot under way ends."""
        self._closing.set()
        self._worker.shutdown(wait=True, cancel_futures=True)
