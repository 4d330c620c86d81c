"""
One simulated CiA 402 slide drive, as a pure function of CAN frames and time.

:meth:`SimulatedDrive.receive` takes a frame and :meth:`SimulatedDrive.tick` the passing of
time; both return the frames the drive sends. Nothing here touches a bus, a clock or a thread,
so tests drive it frame by frame and instant by instant.

What it implements, from its object dictionary (``config/slide_drive.eds`` by default): NMT
(boot-up, start, stop, pre-operational, resets), the heartbeat producer (0x1017) and consumer of
the master's heartbeat (0x1016), an expedited SDO server with CiA 301 abort codes, RPDO1/TPDO1
with the mapping and transmission type the master configures (event timer, on change, or SYNC),
the CiA 402 power state machine with quick stop and fault reaction, profile position mode with the
set-point handshake and software limits (0x607D), homing (method 35, on the current position, and
method 17, on a simulated negative limit switch), following-error supervision (0x6065) and an
EMCY for every fault.
"""

from dataclasses import dataclass, field
import struct

import canopen
from crossstrip_ros.cia402 import objects as od
from crossstrip_ros.cia402 import statemachine as sm
from crossstrip_ros.cia402.statemachine import State
from crossstrip_ros.resources import shared_file
from crossstrip_ros.slide_sim.motion import ProfileMotion

DEFAULT_EDS = shared_file('config/slide_drive.eds')

# EMCY codes the simulated drive raises.
EMCY_HEARTBEAT = 0x8130
EMCY_FOLLOWING_ERROR = 0x8611
EMCY_HOMING = 0x8612
EMCY_PDO_LENGTH = 0x8210

# SDO abort codes (CiA 301).
ABORT_COMMAND = 0x05040001
ABORT_UNSUPPORTED = 0x06010000
ABORT_WRITE_ONLY = 0x06010001
ABORT_READ_ONLY = 0x06010002
ABORT_NO_OBJECT = 0x06020000
ABORT_LENGTH = 0x06070010
ABORT_NO_SUBINDEX = 0x06090011
ABORT_VALUE_RANGE = 0x06090030
ABORT_DEVICE_STATE = 0x08000022

_STRUCT = {1: 'B', 2: 'H', 4: 'I'}
_SIGNED = {canopen.objectdictionary.INTEGER8, canopen.objectdictionary.INTEGER16,
           canopen.objectdictionary.INTEGER32}
_SIZES = {canopen.objectdictionary.INTEGER8: 1, canopen.objectdictionary.UNSIGNED8: 1,
          canopen.objectdictionary.INTEGER16: 2, canopen.objectdictionary.UNSIGNED16: 2,
          canopen.objectdictionary.INTEGER32: 4, canopen.objectdictionary.UNSIGNED32: 4}
_SUPPORTED_MODES = (0, od.PROFILE_POSITION_MODE, od.HOMING_MODE)
_SUPPORTED_HOMING = (od.HOMING_ON_CURRENT_POSITION, od.HOMING_ON_NEGATIVE_LIMIT_SWITCH)
_MOTION_STEP = 0.0005      # s: integration step of the motion profile


@dataclass
class Faults:
    """Fault injection switches (see :class:`SimulatedDrive`)."""

    silent_heartbeat: bool = False      # stop producing heartbeats
    frozen_feedback: bool = False       # stop sending TPDOs
    stalled: bool = False               # the slide no longer follows its demand
    refuse_boot: bool = False           # never boot, answer nothing
    boot_delay: float = 0.0             # s from power-on or reset to the boot-up message
    dropped_sdo_answers: int = 0        # this many SDO requests go unanswered
    deaf_objects: set = field(default_factory=set)   # SDO requests to these go unanswered
    disconnected: bool = False          # cable cut: nothing in or out


class SimulatedDrive:
    """
    A CiA 402 servo drive on a linear slide, in position counts.

    Parameters
    ----------
    node_id : int
        CANopen node id (1 ... 127).
    eds : str
        Object dictionary (EDS) of the drive.
    position : int
        Slide position at power-on, counts; the encoder reads it as it is until homed.
    negative_limit_switch : int
        Slide position of the negative limit switch used by homing method 17, counts.
    now : float
        Time of power-on, s.

    """

    def __init__(self, node_id, eds=DEFAULT_EDS, position=0, negative_limit_switch=-50000,
                 now=0.0):
        if not 1 <= node_id <= 127:
            raise ValueError(f'node_id must be 1 ... 127, got {node_id!r}')
        self.node_id = node_id
        self.dictionary = canopen.import_od(eds, node_id=node_id)
        self.faults = Faults()
        self.negative_limit_switch = negative_limit_switch
        self._slide = ProfileMotion(position)   # physical slide position, counts
        self._encoder_zero = 0.0                 # actual position = slide - encoder zero
        self._values = {}
        self._reset_values(0x0000, 0xFFFF)
        self._nmt = None                         # None: not booted
        self._boot_at = now
        self._last_tick = now
        self._last_heartbeat = now
        self._last_tpdo = now
        self._last_tpdo_data = None
        self._sync_count = 0
        self._master_heartbeat = None            # time of the last master heartbeat
        self._state = State.NOT_READY_TO_SWITCH_ON
        self._controlword = 0
        self._demand = float(position)           # position demand (counts, slide frame)
        self._demand_velocity = 0.0
        self._target = None                      # active profile target (slide frame)
        self._homing = None                      # None, 'search' or 'done'
        self._homing_error = False
        self._set_point_acknowledged = False
        self._internal_limit = False
        self._following_error = False
        self._pending = []                       # frames produced outside receive/tick

    # -- introspection (tests and the host) -------------------------------------------------

    @property
    def state(self):
        """Return the CiA 402 power state."""
        return self._state

    @property
    def nmt_state(self):
        """Return the NMT state byte as heartbeats carry it, or None before boot-up."""
        return self._nmt

    @property
    def slide_position(self):
        """Return where the slide physically is (counts)."""
        return self._slide.position

    @property
    def position_actual(self):
        """Return what the encoder reports (0x6064, counts)."""
        return int(round(self._slide.position - self._encoder_zero))

    @property
    def velocity_actual(self):
        """Return the slide velocity (counts/s)."""
        return self._slide.velocity

    def value(self, index, subindex=0):
        """Return the current value of an object of the dictionary."""
        return self._values[(index, subindex)]

    # -- fault injection ------------------------------------------------------------------

    def inject_fault(self, code, now):
        """Raise a drive fault with the given EMCY error code."""
        self._fault(code, now)

    def power_cycle(self, now):
        """Switch the drive off and on: it boots again after the boot delay."""
        self._reboot(now, 0x0000, 0xFFFF)

    # -- frames in ------------------------------------------------------------------------

    def receive(self, can_id, data, now):
        """Handle one received frame; return the frames sent in answer, [(can_id, bytes)]."""
        if self.faults.disconnected or self.faults.refuse_boot:
            return []
        data = bytes(data)
        out = self._pending
        self._pending = []
        if can_id == od.NMT_COB_ID:
            self._on_nmt(data, now)
        elif self._nmt is None:
            pass
        elif can_id == od.SDO_RX_BASE + self.node_id:
            out += self._on_sdo(data, now)
        elif can_id == od.SYNC_COB_ID:
            out += self._on_sync()
        elif od.HEARTBEAT_BASE < can_id <= od.HEARTBEAT_BASE + 127:
            self._on_heartbeat(can_id - od.HEARTBEAT_BASE, now)
        elif can_id == self._cob_id(od.RPDO1_COMMUNICATION) and self._nmt == od.NMT_OPERATIONAL:
            out += self._on_rpdo(data, now)
        return out

    # -- time -----------------------------------------------------------------------------

    def tick(self, now):
        """Advance the drive to time ``now``; return the frames it sends meanwhile."""
        out, self._pending = self._pending, []
        dt, self._last_tick = max(0.0, now - self._last_tick), now
        if self.faults.refuse_boot or self.faults.disconnected:
            return []
        if self._nmt is None:
            if now >= self._boot_at + self.faults.boot_delay:
                out += self._boot(now)
            return out
        steps = max(1, int(dt / _MOTION_STEP + 0.999999))
        for _ in range(steps):
            self._move(dt / steps, now)
        out += self._pending
        self._pending = []
        self._supervise(now)
        out += self._pending
        self._pending = []
        period = self.value(od.PRODUCER_HEARTBEAT_TIME) / 1000.0
        if period > 0.0 and now - self._last_heartbeat >= period:
            self._last_heartbeat = now
            if not self.faults.silent_heartbeat:
                out.append((od.HEARTBEAT_BASE + self.node_id, bytes([self._nmt])))
        out += self._event_tpdo(now)
        return out

    # -- NMT ------------------------------------------------------------------------------

    def _on_nmt(self, data, now):
        if len(data) < 2 or data[1] not in (0, self.node_id):
            return
        command = data[0]
        if command in (od.NMT_RESET_NODE, od.NMT_RESET_COMMUNICATION):
            application = command == od.NMT_RESET_NODE
            self._reboot(now, 0x1000 if not application else 0x0000,
                         0x1FFF if not application else 0xFFFF)
        elif self._nmt is None:
            return
        elif command == od.NMT_START:
            self._nmt = od.NMT_OPERATIONAL
        elif command == od.NMT_STOP:
            self._nmt = od.NMT_STOPPED
        elif command == od.NMT_PRE_OPERATIONAL:
            self._nmt = od.NMT_PRE_OPERATIONAL_STATE

    def _reboot(self, now, first, last):
        self._reset_values(first, last)
        self._nmt = None
        self._boot_at = now
        self._master_heartbeat = None
        if first == 0x0000:
            self._state = State.NOT_READY_TO_SWITCH_ON
            self._slide.stop()
            self._target = self._homing = None

    def _boot(self, now):
        self._nmt = od.NMT_PRE_OPERATIONAL_STATE
        self._last_heartbeat = self._last_tpdo = now
        if self._state is State.NOT_READY_TO_SWITCH_ON:
            self._state = State.SWITCH_ON_DISABLED
        self._update_statusword()
        return [(od.HEARTBEAT_BASE + self.node_id, bytes([od.NMT_BOOT_UP]))]

    def _on_heartbeat(self, producer, now):
        consumer = self.value(od.CONSUMER_HEARTBEAT_TIME, 1)
        if consumer >> 16 & 0x7F == producer:
            self._master_heartbeat = now

    # -- SDO server -------------------------------------------------------------------------

    def _on_sdo(self, data, now):
        if len(data) != 8 or self._nmt == od.NMT_STOPPED:
            return []
        if self.faults.dropped_sdo_answers > 0:
            self.faults.dropped_sdo_answers -= 1
            return []
        command = data[0] >> 5
        index, subindex = struct.unpack_from('<HB', data, 1)
        if index in self.faults.deaf_objects:
            return []
        if command == 4:                       # abort from the client
            return []
        if command == 1 and data[0] & 0x02:    # expedited download
            size = 4 - (data[0] >> 2 & 0x3) if data[0] & 0x01 else None
            code = self._sdo_write(index, subindex, data[4:8], size, now)
            if code:
                return [self._sdo_abort(index, subindex, code)]
            answer = struct.pack('<BHBI', 0x60, index, subindex, 0)
            return [(od.SDO_TX_BASE + self.node_id, answer)]
        if command == 2:                       # upload
            variable, code = self._variable(index, subindex)
            if code:
                return [self._sdo_abort(index, subindex, code)]
            if not variable.readable:
                return [self._sdo_abort(index, subindex, ABORT_WRITE_ONLY)]
            size = _SIZES.get(variable.data_type)
            if size is None:
                return [self._sdo_abort(index, subindex, ABORT_UNSUPPORTED)]
            raw = self._encode(variable, self._values[(index, subindex)])
            header = 0x43 | (4 - size) << 2
            return [(od.SDO_TX_BASE + self.node_id,
                     struct.pack('<BHB', header, index, subindex) + raw.ljust(4, b'\0'))]
        return [self._sdo_abort(index, subindex, ABORT_COMMAND)]

    def _sdo_abort(self, index, subindex, code):
        return (od.SDO_TX_BASE + self.node_id, struct.pack('<BHBI', 0x80, index, subindex, code))

    def _variable(self, index, subindex):
        if index not in self.dictionary:
            return None, ABORT_NO_OBJECT
        entry = self.dictionary[index]
        if isinstance(entry, canopen.objectdictionary.ODVariable):
            return (entry, 0) if subindex == 0 else (None, ABORT_NO_SUBINDEX)
        if subindex not in entry:
            return None, ABORT_NO_SUBINDEX
        return entry[subindex], 0

    def _sdo_write(self, index, subindex, payload, size, now):
        variable, code = self._variable(index, subindex)
        if code:
            return code
        if not variable.writable:
            return ABORT_READ_ONLY
        expected = _SIZES.get(variable.data_type)
        if expected is None:
            return ABORT_UNSUPPORTED
        if size is not None and size != expected:
            return ABORT_LENGTH
        value = self._decode(variable, payload[:expected])
        code = self._check(index, subindex, value)
        if code:
            return code
        self._write(index, subindex, value, now)
        return 0

    def _check(self, index, subindex, value):
        """Return the abort code for a value this drive refuses, else 0."""
        if index == od.MODES_OF_OPERATION and value not in _SUPPORTED_MODES:
            return ABORT_VALUE_RANGE
        if index == od.HOMING_METHOD and value not in _SUPPORTED_HOMING:
            return ABORT_VALUE_RANGE
        if index in (od.RPDO1_MAPPING, od.TPDO1_MAPPING) and subindex == 0 and value > 8:
            return ABORT_VALUE_RANGE
        pdo_parameters = (od.RPDO1_COMMUNICATION, od.TPDO1_COMMUNICATION, od.RPDO1_MAPPING,
                          od.TPDO1_MAPPING)
        if index in pdo_parameters and self._nmt == od.NMT_OPERATIONAL:
            return ABORT_DEVICE_STATE
        return 0

    @staticmethod
    def _decode(variable, raw):
        fmt = '<' + _STRUCT[len(raw)]
        value = struct.unpack(fmt, raw)[0]
        if variable.data_type in _SIGNED and value >= 1 << (8 * len(raw) - 1):
            value -= 1 << (8 * len(raw))
        return value

    @staticmethod
    def _encode(variable, value):
        size = _SIZES[variable.data_type]
        return struct.pack('<' + _STRUCT[size], value & ((1 << 8 * size) - 1))

    # -- object dictionary ----------------------------------------------------------------

    def _reset_values(self, first, last):
        for index in self.dictionary:
            if not first <= index <= last:
                continue
            entry = self.dictionary[index]
            variables = ([entry] if isinstance(entry, canopen.objectdictionary.ODVariable)
                         else list(entry.values()))
            for variable in variables:
                default = variable.default
                self._values[(variable.index, variable.subindex)] = (
                    int(default) if isinstance(default, (int, float)) else 0)

    def _write(self, index, subindex, value, now):
        self._values[(index, subindex)] = value
        if index == od.CONTROLWORD:
            self._on_controlword(value, now)
        elif index == od.MODES_OF_OPERATION:
            self._values[(od.MODES_OF_OPERATION_DISPLAY, 0)] = value
            self._target = None
            self._homing = None
            self._homing_error = False
        elif index == od.CONSUMER_HEARTBEAT_TIME:
            self._master_heartbeat = None

    def _cob_id(self, communication):
        cob_id = self.value(communication, 1)
        return None if cob_id & od.PDO_INVALID else cob_id & 0x7FF

    def _mapping(self, mapping):
        entries = []
        for sub in range(1, self.value(mapping, 0) + 1):
            entry = self.value(mapping, sub)
            entries.append((entry >> 16, entry >> 8 & 0xFF, entry & 0xFF))
        return entries

    # -- PDOs -----------------------------------------------------------------------------

    def _on_rpdo(self, data, now):
        entries = self._mapping(od.RPDO1_MAPPING)
        if len(data) < sum(bits for _, _, bits in entries) // 8:
            return [self._emcy(EMCY_PDO_LENGTH, 0x10)]
        offset = 0
        written = []
        for index, subindex, bits in entries:
            variable, code = self._variable(index, subindex)
            raw = data[offset:offset + bits // 8]
            offset += bits // 8
            if not code:
                written.append((index, subindex, self._decode(variable, raw)))
        # Target first, controlword last: a new set-point must see its target.
        for index, subindex, value in sorted(written, key=lambda w: w[0] == od.CONTROLWORD):
            self._write(index, subindex, value, now)
        return []

    def _tpdo_data(self):
        raw = b''
        for index, subindex, bits in self._mapping(od.TPDO1_MAPPING):
            variable, code = self._variable(index, subindex)
            if code:
                raw += bytes(bits // 8)
            else:
                raw += self._encode(variable, self._values[(index, subindex)])[:bits // 8]
        return raw

    def _tpdo_frame(self, now):
        cob_id = self._cob_id(od.TPDO1_COMMUNICATION)
        if cob_id is None or self._nmt != od.NMT_OPERATIONAL or self.faults.frozen_feedback:
            return []
        self._values[(od.POSITION_ACTUAL_VALUE, 0)] = self.position_actual
        self._last_tpdo = now
        self._last_tpdo_data = self._tpdo_data()
        return [(cob_id, self._last_tpdo_data)]

    def _event_tpdo(self, now):
        kind = self.value(od.TPDO1_COMMUNICATION, 2)
        if kind < 254:
            return []
        period = self.value(od.TPDO1_COMMUNICATION, 5) / 1000.0
        self._values[(od.POSITION_ACTUAL_VALUE, 0)] = self.position_actual
        changed = self._tpdo_data()[:2] != (self._last_tpdo_data or b'')[:2]
        if changed or (period > 0.0 and now - self._last_tpdo >= period):
            return self._tpdo_frame(now)
        return []

    def _on_sync(self):
        kind = self.value(od.TPDO1_COMMUNICATION, 2)
        if not 1 <= kind <= 240:
            return []
        self._sync_count += 1
        if self._sync_count % kind:
            return []
        return self._tpdo_frame(self._last_tick)

    # -- EMCY and faults --------------------------------------------------------------------

    def _emcy(self, code, register):
        return (od.EMCY_BASE + self.node_id, struct.pack('<HB5x', code, register))

    def _fault(self, code, now):
        if self._state in (State.FAULT, State.FAULT_REACTION_ACTIVE):
            return
        register = 0x01 | {0x2: 0x02, 0x3: 0x04, 0x4: 0x08}.get(code >> 12, 0)
        if code >> 8 in (0x81, 0x82):
            register |= 0x10
        elif code >> 12 == 0x8:
            register |= 0x20
        self._values[(od.ERROR_REGISTER, 0)] = register
        self._values[(0x603F, 0)] = code
        self._state = State.FAULT_REACTION_ACTIVE
        self._target = None
        self._homing = None
        self._update_statusword()
        self._pending.append(self._emcy(code, register))

    # -- CiA 402 ----------------------------------------------------------------------------

    def _on_controlword(self, controlword, now):
        previous, self._controlword = self._controlword, controlword
        state = self._state
        if controlword & sm.CW_FAULT_RESET and not previous & sm.CW_FAULT_RESET:
            if state is State.FAULT:
                self._state = State.SWITCH_ON_DISABLED
                self._values[(od.ERROR_REGISTER, 0)] = 0
                self._values[(0x603F, 0)] = 0
                self._following_error = False
                self._pending.append(self._emcy(0x0000, 0))
            self._update_statusword()
            return
        low = controlword & 0x8F
        if state in (State.FAULT, State.FAULT_REACTION_ACTIVE, State.NOT_READY_TO_SWITCH_ON):
            pass
        elif controlword & 0x82 == 0x00:                              # disable voltage
            self._state = State.SWITCH_ON_DISABLED
        elif controlword & 0x86 == 0x02:                              # quick stop
            if state is State.OPERATION_ENABLED:
                self._state = State.QUICK_STOP_ACTIVE
                self._target = None
                self._homing = None
            elif state in (State.READY_TO_SWITCH_ON, State.SWITCHED_ON):
                self._state = State.SWITCH_ON_DISABLED
        elif controlword & 0x87 == 0x06:                              # shutdown
            if state in (State.SWITCH_ON_DISABLED, State.SWITCHED_ON, State.OPERATION_ENABLED):
                self._state = State.READY_TO_SWITCH_ON
        elif low == 0x07:                                             # switch on
            if state in (State.READY_TO_SWITCH_ON, State.OPERATION_ENABLED):
                self._state = State.SWITCHED_ON
        elif low == 0x0F:                                             # enable operation
            if state in (State.READY_TO_SWITCH_ON, State.SWITCHED_ON, State.QUICK_STOP_ACTIVE):
                if state is not State.QUICK_STOP_ACTIVE:
                    self._demand = self._slide.position
                self._state = State.OPERATION_ENABLED
        if self._state is not State.OPERATION_ENABLED and state is State.OPERATION_ENABLED:
            if self._state is not State.QUICK_STOP_ACTIVE:
                self._slide.stop()
                self._target = None
                self._homing = None
        if self._state is State.OPERATION_ENABLED:
            self._operation_mode_bits(previous, controlword)
        self._update_statusword()

    def _operation_mode_bits(self, previous, controlword):
        rising = controlword & sm.CW_NEW_SET_POINT and not previous & sm.CW_NEW_SET_POINT
        mode = self.value(od.MODES_OF_OPERATION_DISPLAY)
        if mode == od.PROFILE_POSITION_MODE:
            if rising:
                target = self.value(od.TARGET_POSITION)
                low = self.value(od.SOFTWARE_POSITION_LIMIT, 1)
                high = self.value(od.SOFTWARE_POSITION_LIMIT, 2)
                self._internal_limit = not low <= target <= high
                target = min(max(target, low), high)
                self._target = target + self._encoder_zero
                self._set_point_acknowledged = True
            elif not controlword & sm.CW_NEW_SET_POINT:
                self._set_point_acknowledged = False
        elif mode == od.HOMING_MODE:
            if rising:
                self._homing_error = False
                if self.value(od.HOMING_METHOD) == od.HOMING_ON_CURRENT_POSITION:
                    self._home_here()
                else:
                    self._homing = 'search'
            elif not controlword & sm.CW_HOMING_START and self._homing == 'search':
                self._homing = None                   # homing interrupted

    def _home_here(self):
        self._encoder_zero = self._slide.position - self.value(od.HOME_OFFSET)
        self._demand = self._slide.position
        self._homing = 'done'

    def _move(self, dt, now):
        state = self._state
        if state in (State.QUICK_STOP_ACTIVE, State.FAULT_REACTION_ACTIVE):
            if self._slide.brake(dt, self.value(od.QUICK_STOP_DECELERATION)):
                if state is State.FAULT_REACTION_ACTIVE:
                    self._state = State.FAULT
                elif self.value(od.QUICK_STOP_OPTION_CODE) < 5:
                    self._state = State.SWITCH_ON_DISABLED
            self._demand = self._slide.position
        elif state is State.OPERATION_ENABLED and not self._controlword & sm.CW_HALT:
            self._follow_profile(dt, now)
        elif state is State.OPERATION_ENABLED:
            self._slide.brake(dt, self.value(od.PROFILE_DECELERATION))
            self._demand = self._slide.position
        self._update_statusword()

    def _follow_profile(self, dt, now):
        mode = self.value(od.MODES_OF_OPERATION_DISPLAY)
        if mode == od.HOMING_MODE and self._homing == 'search':
            speed = self.value(od.HOMING_SPEEDS, 1)
            self._slide.step(dt, self.negative_limit_switch, speed,
                             self.value(od.HOMING_ACCELERATION),
                             self.value(od.HOMING_ACCELERATION))
            self._demand = self._slide.position
            if self._slide.position <= self.negative_limit_switch:
                self._home_here()
            return
        if mode != od.PROFILE_POSITION_MODE or self._target is None:
            return
        if self.faults.stalled:
            # The demand runs on; the slide does not move.
            demand = ProfileMotion(self._demand)
            demand.velocity = self._demand_velocity
            demand.step(dt, self._target, self.value(od.PROFILE_VELOCITY),
                        self.value(od.PROFILE_ACCELERATION), self.value(od.PROFILE_DECELERATION))
            self._demand, self._demand_velocity = demand.position, demand.velocity
            self._slide.stop()
            window = self.value(od.FOLLOWING_ERROR_WINDOW)
            if abs(self._demand - self._slide.position) > window:
                self._following_error = True
                self._fault(EMCY_FOLLOWING_ERROR, now)
            return
        self._slide.step(dt, self._target, self.value(od.PROFILE_VELOCITY),
                         self.value(od.PROFILE_ACCELERATION), self.value(od.PROFILE_DECELERATION))
        self._demand, self._demand_velocity = self._slide.position, self._slide.velocity

    def _supervise(self, now):
        consumer = self.value(od.CONSUMER_HEARTBEAT_TIME, 1)
        timeout = (consumer & 0xFFFF) / 1000.0
        if timeout > 0.0 and self._master_heartbeat is not None \
                and now - self._master_heartbeat > timeout:
            self._master_heartbeat = None          # one event per loss
            if self._nmt == od.NMT_OPERATIONAL and self._state not in (
                    State.FAULT, State.FAULT_REACTION_ACTIVE):
                self._fault(EMCY_HEARTBEAT, now)
            else:
                self._pending.append(self._emcy(EMCY_HEARTBEAT, 0x11))

    def _update_statusword(self):
        word = sm.STATE_BITS[self._state] | sm.SW_REMOTE
        if self._state not in (State.SWITCH_ON_DISABLED, State.NOT_READY_TO_SWITCH_ON):
            word |= sm.SW_VOLTAGE_ENABLED
        if self._state is not State.QUICK_STOP_ACTIVE and self._state in (
                State.READY_TO_SWITCH_ON, State.SWITCHED_ON, State.OPERATION_ENABLED):
            word |= sm.SW_QUICK_STOP
        mode = self.value(od.MODES_OF_OPERATION_DISPLAY)
        at_rest = self._slide.velocity == 0.0
        if self._state is State.OPERATION_ENABLED:
            if mode == od.PROFILE_POSITION_MODE:
                if self._set_point_acknowledged:
                    word |= sm.SW_SET_POINT_ACKNOWLEDGE
                if at_rest and (self._target is None or self._slide.position == self._target
                                or self._controlword & sm.CW_HALT):
                    word |= sm.SW_TARGET_REACHED
                if self._internal_limit:
                    word |= sm.SW_INTERNAL_LIMIT
            elif mode == od.HOMING_MODE:
                if self._homing == 'done':
                    word |= sm.SW_HOMING_ATTAINED | sm.SW_TARGET_REACHED
                elif self._homing is None and at_rest:
                    word |= sm.SW_TARGET_REACHED
                if self._homing_error:
                    word |= sm.SW_HOMING_ERROR
        if self._following_error:
            word |= sm.SW_FOLLOWING_ERROR
        self._values[(od.STATUSWORD, 0)] = word
