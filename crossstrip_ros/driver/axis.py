"""
One slide drive as the master sees it: SDO work on a worker thread, PDOs and supervision.

Threads: the python-can Notifier thread only stores what arrives (TPDO, heartbeat, EMCY) under a
lock; SDO transfers run on this axis's own single worker thread (canopen's SDO client is not
thread-safe, and SDO must never block the Notifier); everything else runs in :meth:`Axis.step`,
called periodically by the owner, and never blocks.
"""

from collections import deque
from concurrent.futures import ThreadPoolExecutor
import logging
import struct
import threading
import time

import can
import canopen
from canopen.sdo.exceptions import SdoAbortedError, SdoCommunicationError
from crossstrip_ros.cia402 import objects as od
from crossstrip_ros.cia402 import statemachine as sm
from crossstrip_ros.cia402.codes import emcy_text, sdo_abort_text
from crossstrip_ros.cia402.statemachine import decode_state, next_controlword, State

_LOG = logging.getLogger(__name__)

# Controlwords of profile position mode (enable operation plus mode bits).
_SET_POINT = sm.ENABLE_OPERATION | sm.CW_NEW_SET_POINT | sm.CW_CHANGE_SET_IMMEDIATELY   # 0x3F
_HOLD_SET_POINT = sm.ENABLE_OPERATION | sm.CW_CHANGE_SET_IMMEDIATELY                     # 0x2F
_HOMING_START = sm.ENABLE_OPERATION | sm.CW_HOMING_START                                 # 0x1F
_RESEND_AFTER = 0.1    # s before an unanswered controlword is sent again
_VELOCITY_WINDOW = 0.01   # s of feedback the velocity estimate spans (two TPDOs at 5 ms)


class AxisError(Exception):
    """A drive could not be booted, configured or driven; the message says why."""


def load_dictionary(eds, node_id, joint):
    """Load and check a drive's object dictionary; raise ValueError naming what is wrong."""
    try:
        dictionary = canopen.import_od(eds, node_id=node_id)
    except (OSError, ValueError, KeyError) as error:
        raise ValueError(f'{joint}: cannot read the object dictionary {eds!r}: {error}') from None
    for index in od.MANDATORY_OBJECTS:
        if index not in dictionary:
            names = {od.CONTROLWORD: 'controlword', od.STATUSWORD: 'statusword',
                     od.MODES_OF_OPERATION: 'modes of operation',
                     od.MODES_OF_OPERATION_DISPLAY: 'modes of operation display',
                     od.POSITION_ACTUAL_VALUE: 'position actual value',
                     od.TARGET_POSITION: 'target position'}
            raise ValueError(f'{joint}: the object dictionary {eds!r} lacks the mandatory '
                             f'object 0x{index:04X} ({names[index]})')
    return dictionary


class Axis:
    """
    The master's view of one CiA 402 slide drive.

    Parameters
    ----------
    config : AxisConfig
    master : MasterConfig
    network : canopen.Network
        Connected network the drive is on.
    dictionary : canopen.ObjectDictionary, optional
        The drive's dictionary, already loaded by :func:`load_dictionary`.

    """

    def __init__(self, config, master, network, dictionary=None):
        self.config = config
        self.master = master
        self.network = network
        self.scaling = config.scaling
        if dictionary is None:
            dictionary = load_dictionary(config.eds, config.node_id, config.joint)
        self.node = canopen.RemoteNode(config.node_id, dictionary)
        network.add_node(self.node)
        self.node.sdo.RESPONSE_TIMEOUT = master.sdo_timeout
        self.node.sdo.MAX_RETRIES = 1     # canopen counts attempts: 1 = no retry, fail fast
        self._worker = ThreadPoolExecutor(1, thread_name_prefix=f'sdo-{config.joint}')
        self._lock = threading.Lock()
        self._bootup = threading.Event()
        self._started = threading.Event()
        self._restarted = False
        # Written on the Notifier thread, read under the lock.
        self._statusword = None
        self._position = None
        self._feedback_time = None
        self._heartbeat_time = None
        self._nmt_state = None
        self._emcys = deque()
        self._history = deque()
        self.last_emcy = ''
        id_ = config.node_id
        network.subscribe(od.TPDO1_BASE + id_, self._on_tpdo)
        network.subscribe(od.HEARTBEAT_BASE + id_, self._on_heartbeat)
        network.subscribe(od.EMCY_BASE + id_, self._on_emcy)
        # Owned by step() (the owner's thread).
        self.warnings = []
        self.operational = False
        self.power_target = None
        self.homed = False
        self._job = None
        self._job_name = ''
        self._controlword = None
        self._controlword_time = 0.0
        self._target = None            # counts of the last set-point sent
        self._pending_target = None    # counts waiting for the handshake
        self._awaiting_ack = False
        self._homing = None            # None, 'mode', 'start', 'running', 'restore'
        self._homing_deadline = 0.0
        self._faulted = False
        self._watch_from = 0.0         # supervision ignores silence before this instant

    # -- Notifier thread: store only --------------------------------------------------------

    def _on_tpdo(self, can_id, data, timestamp):
        if len(data) < 6:
            return
        statusword, position = struct.unpack_from(od.TPDO1_FORMAT, data)
        now = time.monotonic()
        with self._lock:
            self._statusword, self._position, self._feedback_time = statusword, position, now
            self._history.append((now, position))
            while self._history and now - self._history[0][0] > _VELOCITY_WINDOW:
                self._history.popleft()

    def _on_heartbeat(self, can_id, data, timestamp):
        if not data:
            return
        with self._lock:
            self._heartbeat_time, self._nmt_state = time.monotonic(), data[0] & 0x7F
        if data[0] == od.NMT_BOOT_UP:
            if self.operational:
                self._restarted = True      # not our reset: the drive restarted by itself
            self._bootup.set()
        elif data[0] & 0x7F == od.NMT_OPERATIONAL:
            self._started.set()

    def _on_emcy(self, can_id, data, timestamp):
        if len(data) < 3:
            return
        code, register = struct.unpack_from('<HB', data)
        with self._lock:
            self._emcys.append((code, register))

    # -- feedback ---------------------------------------------------------------------------

    def feedback(self):
        """Return (statusword, position m, velocity m/s, feedback age s, heartbeat age s)."""
        now = time.monotonic()
        with self._lock:
            statusword, position = self._statusword, self._position
            feedback_age = None if self._feedback_time is None else now - self._feedback_time
            heartbeat_age = None if self._heartbeat_time is None else now - self._heartbeat_time
            history = list(self._history)
        if position is None:
            return statusword, None, None, feedback_age, heartbeat_age
        velocity = 0.0
        if len(history) >= 2 and history[-1][0] > history[0][0]:
            velocity = ((history[-1][1] - history[0][1]) / (history[-1][0] - history[0][0])
                        / self.scaling.counts_per_meter)
        return statusword, self.scaling.to_meters(position), velocity, feedback_age, \
            heartbeat_age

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
        """Return None while an SDO job runs, else (name, error message or None) once."""
        if self._job is None or not self._job.done():
            return None
        job, self._job = self._job, None
        error = job.exception()
        return self._job_name, None if error is None else str(error)

    @property
    def busy(self):
        """Return True while an SDO job runs."""
        return self._job is not None

    def _write(self, index, subindex, value, optional=False):
        """SDO-write one object (worker thread); skip a missing optional one with a warning."""
        dictionary = self.node.object_dictionary
        entry = dictionary.get(index)
        if entry is not None and not isinstance(entry, canopen.objectdictionary.ODVariable):
            entry = entry.get(subindex)
        name = f'0x{index:04X}:{subindex:02X}'
        if entry is None:
            if optional:
                message = (f"{self.config.joint}: the drive's dictionary lacks {name}; "
                           'not configured')
                if message not in self.warnings:
                    self.warnings.append(message)
                    _LOG.warning(message)
                return
            raise AxisError(f"{self.config.joint}: the drive's dictionary lacks {name}")
        name = f'{name} ({entry.name})'
        variable = self.node.sdo[index] if subindex == 0 and isinstance(
            dictionary[index], canopen.objectdictionary.ODVariable) else \
            self.node.sdo[index][subindex]
        try:
            variable.raw = value
        except SdoAbortedError as error:
            raise AxisError(f'{self.config.joint} (node {self.config.node_id}): writing {value} '
                            f'to {name} failed: {sdo_abort_text(error.code)}') from None
        except SdoCommunicationError as error:
            raise AxisError(f'{self.config.joint} (node {self.config.node_id}): writing {name} '
                            f'timed out ({error}; SDO timeout '
                            f'{self.master.sdo_timeout} s)') from None

    def start_boot(self, keep_homing=False):
        """
        Start boot-up and configuration (NMT reset, wait for boot-up, SDO set-up, start).

        With ``keep_homing`` (a recover) the axis stays homed: resetting communication keeps
        the drive's position; only a drive that restarted by itself must be homed again.
        """
        self.operational = False
        self.homed = self.homed and keep_homing and not self._restarted
        self._restarted = False
        self._controlword = None
        self._awaiting_ack = False
        self._homing = None
        self._submit('boot', self._boot_and_configure)

    def _boot_and_configure(self):
        master = self.master
        joint, node_id = self.config.joint, self.config.node_id
        for _ in range(master.boot_retries + 1):
            self._bootup.clear()
            self.network.send_message(od.NMT_COB_ID, bytes([od.NMT_RESET_COMMUNICATION,
                                                            node_id]))
            if self._bootup.wait(master.boot_timeout):
                break
        else:
            raise AxisError(f'{joint}: drive node {node_id} did not answer: no boot-up message '
                            f'within {master.boot_timeout} s after each of '
                            f'{master.boot_retries + 1} NMT reset communication commands')
        # A boot-up the drive sent on its own (it power-cycled) can arrive just after we cleared
        # the event, and our reset's own boot-up later, in the middle of the configuration,
        # which the reset would then have wiped. So configure until no boot-up arrived during it.
        for _ in range(master.boot_retries + 2):
            self._bootup.clear()
            self._check_device_type()
            self._configure()
            if not self._bootup.is_set():
                break
            _LOG.warning('%s: drive node %d restarted while being configured; configuring '
                         'again', joint, node_id)
        else:
            raise AxisError(f'{joint}: drive node {node_id} keeps restarting while being '
                            f'configured')
        self._started.clear()
        self.network.send_message(od.NMT_COB_ID, bytes([od.NMT_START, node_id]))
        # Operational once its own heartbeat says so (the drive's last one said pre-operational).
        if not self._started.wait(master.boot_timeout):
            raise AxisError(f'{joint}: drive node {node_id} did not report NMT operational '
                            f'within {master.boot_timeout} s after NMT start')

    def _check_device_type(self):
        """Read 0x1000 until the drive answers; warn if it is not a CiA 402 device."""
        # A boot-up the drive sent just before our reset (it power-cycled by itself) can
        # arrive after it, while the drive is rebooting again and deaf: retry the first SDO.
        joint, node_id = self.config.joint, self.config.node_id
        for _ in range(self.master.boot_retries + 2):
            try:
                device_type = int.from_bytes(self.node.sdo.upload(0x1000, 0)[:4], 'little')
                break
            except SdoCommunicationError:
                continue
            except SdoAbortedError as error:
                raise AxisError(f'{joint} (node {node_id}): reading the device type failed: '
                                f'{sdo_abort_text(error.code)}') from None
        else:
            raise AxisError(f'{joint}: drive node {node_id} sent its boot-up message but does '
                            f'not answer SDO requests (timeout {self.master.sdo_timeout} s)')
        if device_type & 0xFFFF != 402:
            message = (f'{joint}: drive node {node_id} reports device type 0x{device_type:08X}, '
                       f'not a CiA 402 drive profile')
            if message not in self.warnings:
                self.warnings.append(message)
                _LOG.warning(message)

    def _configure(self):
        config, master, scaling = self.config, self.master, self.config.scaling
        node_id = config.node_id
        self._write(od.PRODUCER_HEARTBEAT_TIME, 0, round(master.heartbeat_period * 1000))
        self._write(od.CONSUMER_HEARTBEAT_TIME, 1,
                    master.master_node_id << 16 | round(master.consumer_timeout * 1000),
                    optional=True)
        self._configure_pdo(od.RPDO1_COMMUNICATION, od.RPDO1_MAPPING, od.RPDO1_BASE + node_id,
                            od.TRANSMISSION_EVENT, None, od.RPDO1_ENTRIES)
        if master.feedback_sync:
            kind, timer = od.TRANSMISSION_SYNC, None
        else:
            kind, timer = od.TRANSMISSION_EVENT, max(1, round(master.feedback_period * 1000))
        self._configure_pdo(od.TPDO1_COMMUNICATION, od.TPDO1_MAPPING, od.TPDO1_BASE + node_id,
                            kind, timer, od.TPDO1_ENTRIES)
        self._write(od.PROFILE_VELOCITY, 0, scaling.speed_to_counts(config.velocity), True)
        self._write(od.PROFILE_ACCELERATION, 0, scaling.speed_to_counts(config.acceleration),
                    True)
        self._write(od.PROFILE_DECELERATION, 0, scaling.speed_to_counts(config.deceleration),
                    True)
        low, high = scaling.limits_to_counts(config.limits)
        self._write(od.SOFTWARE_POSITION_LIMIT, 1, low, True)
        self._write(od.SOFTWARE_POSITION_LIMIT, 2, high, True)
        self._write(od.HOMING_METHOD, 0, config.homing_method, True)
        self._write(od.HOMING_SPEEDS, 1, scaling.speed_to_counts(config.homing_speed), True)
        self._write(od.HOMING_SPEEDS, 2, scaling.speed_to_counts(config.homing_zero_speed), True)
        self._write(od.HOMING_ACCELERATION, 0,
                    scaling.speed_to_counts(config.homing_acceleration), True)
        self._write(od.MODES_OF_OPERATION, 0, od.PROFILE_POSITION_MODE)

    def _configure_pdo(self, communication, mapping, cob_id, kind, timer, entries):
        self._write(communication, 1, od.PDO_INVALID | cob_id)
        self._write(communication, 2, kind)
        if timer is not None:
            self._write(communication, 5, timer)
        self._write(mapping, 0, 0)
        for sub, entry in enumerate(entries, start=1):
            self._write(mapping, sub, od.mapping_entry(*entry))
        self._write(mapping, 0, len(entries))
        self._write(communication, 1, cob_id)

    def _set_mode(self, mode):
        self._submit(f'mode {mode}', lambda: self._write(od.MODES_OF_OPERATION, 0, mode))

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
            self.network.send_message(od.RPDO1_BASE + self.config.node_id,
                                      struct.pack(od.RPDO1_FORMAT, controlword, target))
        except (can.CanError, OSError, RuntimeError) as error:
            raise AxisError(f'{self.config.joint}: sending controlword 0x{controlword:04X} '
                            f'failed: {error}') from None

    def move(self, position):
        """Send a new set-point (m) now, or as soon as the previous one is acknowledged."""
        counts = self.scaling.to_counts(position)
        if self._awaiting_ack:
            self._pending_target = counts
        else:
            self._awaiting_ack = True
            self._send(_SET_POINT, counts)

    def link_alive(self, heartbeat_timeout, stale_timeout):
        """Return True if the drive is configured, NMT operational, heard and feeding back."""
        now = time.monotonic()
        with self._lock:
            heartbeat_time, feedback_time = self._heartbeat_time, self._feedback_time
            nmt_state = self._nmt_state
        return (self.operational and not self._restarted and nmt_state == od.NMT_OPERATIONAL
                and heartbeat_time is not None and now - heartbeat_time <= heartbeat_timeout
                and feedback_time is not None and now - feedback_time <= stale_timeout)

    def watch_from(self, now):
        """Restart the heartbeat and feedback supervision at ``now`` (after a recover)."""
        self._watch_from = now
        # A fault the drive has now (perhaps raised while we could not hear it) is what the
        # recover resets; only a fault that appears after it trips again.
        self._faulted = True

    def quick_stop(self):
        """Command a quick stop at once (the drive ramps down and holds); never raises."""
        self.power_target = State.QUICK_STOP_ACTIVE
        self._pending_target = None
        self._awaiting_ack = False
        self._homing = None
        if self.operational and self.state is State.OPERATION_ENABLED:
            try:
                self._send(sm.QUICK_STOP)
            except AxisError as error:
                _LOG.error('%s', error)       # step() keeps resending it

    def start_homing(self, now):
        """Begin the configured homing (mode 6); progress is made in step()."""
        self.homed = False
        self._homing = 'mode'
        self._homing_deadline = now + self.master.homing_timeout
        self._set_mode(od.HOMING_MODE)

    @property
    def homing(self):
        """Return True while homing runs."""
        return self._homing is not None

    # -- the cycle --------------------------------------------------------------------------

    def supervise(self, now):
        """Return a fault description if the drive is faulted, silent or stale, else None."""
        with self._lock:
            emcys = list(self._emcys)
            self._emcys.clear()
            heartbeat_time, feedback_time, statusword = (self._heartbeat_time,
                                                         self._feedback_time, self._statusword)
        fault = None
        for code, register in emcys:
            text = emcy_text(code, register)
            if code != 0:
                self.last_emcy = text
                fault = fault or f'{self.config.joint}: drive reported {text}'
        if not self.operational:
            return fault
        joint, master = self.config.joint, self.master
        # After a recover, silence before it does not count: the link gets a fresh start.
        heartbeat_time = max(heartbeat_time or self._watch_from, self._watch_from)
        feedback_time = max(feedback_time or self._watch_from, self._watch_from)
        if now - heartbeat_time > master.heartbeat_timeout:
            return fault or (f'{joint}: heartbeat lost (none for {now - heartbeat_time:.3f} s; '
                             f'timeout {master.heartbeat_timeout} s)')
        if now - feedback_time > master.stale_timeout:
            return fault or (f'{joint}: feedback stale (no TPDO for {now - feedback_time:.3f} s;'
                             f' timeout {master.stale_timeout} s)')
        with self._lock:
            nmt_state = self._nmt_state
        if nmt_state is not None and nmt_state != od.NMT_OPERATIONAL:
            names = {od.NMT_BOOT_UP: 'booting (it restarted)', od.NMT_STOPPED: 'stopped',
                     od.NMT_PRE_OPERATIONAL_STATE: 'pre-operational'}
            return fault or (f'{joint}: the drive left NMT operational: '
                             f'{names.get(nmt_state, hex(nmt_state))}')
        # A fault without its EMCY (lost, or a drive that sends none) shows in the statusword;
        # only its rising edge trips, so a recover can reset a fault that is still there.
        faulted = statusword is not None and bool(statusword & sm.SW_FAULT)
        rising, self._faulted = faulted and not self._faulted, faulted
        if rising:
            return fault or f'{joint}: drive in fault (statusword 0x{statusword:04X})'
        return fault

    def step(self, now):
        """Do this cycle's part of the work; return a list of (level, message) events."""
        events = []
        result = self.job_result()
        if result is not None:
            name, error = result
            if error:
                raise AxisError(error)
            if name == 'boot':
                self.operational = True
                self._watch_from = now
                events.append(('info', f'{self.config.joint}: drive node '
                                       f'{self.config.node_id} configured and started'))
            elif self._homing == 'mode':
                self._homing = 'start'
            elif self._homing == 'restore':
                self._homing = None
                self.homed = True
                events.append(('info', f'{self.config.joint}: homed'))
        if not self.operational or self.busy:
            return events
        state = self.state
        statusword = self.statusword or 0
        if self._homing in ('start', 'running'):
            events += self._step_homing(now, state, statusword)
        elif self.power_target is not None:
            self._step_power(now, state)
            if state is State.OPERATION_ENABLED and self.power_target is State.OPERATION_ENABLED:
                self._step_set_point(now, statusword)
        return events

    def _step_power(self, now, state):
        controlword = next_controlword(state, self.power_target)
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
        acknowledged = statusword & sm.SW_SET_POINT_ACKNOWLEDGE
        if self._awaiting_ack and self._controlword == _SET_POINT and acknowledged:
            self._send(_HOLD_SET_POINT, now=now)
        elif self._awaiting_ack and self._controlword == _HOLD_SET_POINT and not acknowledged:
            self._awaiting_ack = False
            if self._pending_target is not None:
                target, self._pending_target = self._pending_target, None
                self._awaiting_ack = True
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
        if self._homing == 'start':
            if self._controlword != _HOLD_SET_POINT:
                self._send(_HOLD_SET_POINT, now=now)      # bit 4 low first: homing starts on
            else:                                         # its rising edge
                self._send(_HOMING_START, now=now)
                self._homing = 'running'
            return []
        if statusword & sm.SW_HOMING_ERROR:
            self._homing = None
            raise AxisError(f'{joint}: the drive reported a homing error '
                            f'(statusword 0x{statusword:04X})')
        if statusword & sm.SW_HOMING_ATTAINED and statusword & sm.SW_TARGET_REACHED:
            with self._lock:
                position = self._position
            self._send(_HOLD_SET_POINT, position, now)
            self._homing = 'restore'
            self._set_mode(od.PROFILE_POSITION_MODE)
        return []

    def close(self):
        """Stop the SDO worker (after the owner stopped the drive)."""
        self._worker.shutdown(wait=True, cancel_futures=True)
