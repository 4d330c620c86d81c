"""
One simulated CiA 402 slide drive, as a pure function of CAN frames and time.

:meth:`SimulatedDrive.receive` takes a frame and :meth:`SimulatedDrive.tick` the passing of
time; both return the frames the drive sends. Nothing here touches a bus, a clock or a thread,
so tests drive it frame by frame and instant by instant.

The drive is its parts, one per protocol concern: the object values of its dictionary
(``config/slide_drive.eds`` by default; :mod:`.store`), the NMT slave with the heartbeat
producer and consumer (:mod:`.nmt`), the expedited SDO server (:mod:`.sdo_server`), RPDO1 and
TPDO1 as the master maps them (:mod:`.pdo`), and the CiA 402 device on its slide
(:mod:`.device`); plus fault injection.
"""

from dataclasses import dataclass, field
import struct

import canopen
from crossstrip_ros.cia402 import objects as od
from crossstrip_ros.cia402.statemachine import State
from crossstrip_ros.resources import shared_file
from crossstrip_ros.slide_sim.device import Cia402Device, COAST_DECELERATION
from crossstrip_ros.slide_sim.nmt import NmtSlave, Reset
from crossstrip_ros.slide_sim.pdo import Pdo, TransmitPdo
from crossstrip_ros.slide_sim.sdo_server import SdoServer
from crossstrip_ros.slide_sim.store import ObjectStore

DEFAULT_EDS = shared_file('config/slide_drive.eds')

# EMCY codes the simulated drive raises.
EMCY_HEARTBEAT = 0x8130
EMCY_PDO_LENGTH = 0x8210
ABORT_DEVICE_STATE = 0x08000022

_MOTION_STEP = 0.0005      # s: integration step of the motion profile
_PDO_PARAMETERS = (od.RPDO1_COMMUNICATION, od.TPDO1_COMMUNICATION, od.RPDO1_MAPPING,
                   od.TPDO1_MAPPING)


@dataclass
class Faults:
    """Fault injection switches (see :class:`SimulatedDrive`)."""

    silent_heartbeat: bool = False      # stop producing heartbeats
    frozen_feedback: bool = False       # stop sending TPDOs
    stalled: bool = False               # the slide no longer follows its demand
    jammed: bool = False                # the slide is held fast, the drive sees no error
    refuse_boot: bool = False           # never boot, answer nothing
    boot_delay: float = 0.0             # s from power-on or reset to the boot-up message
    dropped_sdo_answers: int = 0        # this many SDO requests go unanswered
    sdo_delay: float = 0.0              # s each SDO answer takes (a busy drive: late frames)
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
    absolute_encoder : bool
        The encoder keeps its reading through a power cycle (an incremental one restarts at 0).
    coast_deceleration : float
        How a slide whose power stage is cut slows down (counts/s^2, friction); ``math.inf``
        stops it at once (ideal motion).

    """

    def __init__(self, node_id, eds=DEFAULT_EDS, position=0, negative_limit_switch=-50000,
                 now=0.0, absolute_encoder=False, coast_deceleration=COAST_DECELERATION):
        if not 1 <= node_id <= 127:
            raise ValueError(f'node_id must be 1 ... 127, got {node_id!r}')
        self.node_id = node_id
        self.dictionary = canopen.import_od(eds, node_id=node_id)
        self.faults = Faults()
        self.store = ObjectStore(self.dictionary)
        self.nmt = NmtSlave(node_id, self.store, now)
        self.device = Cia402Device(self.store, self.faults, self._emergency, position,
                                   negative_limit_switch, absolute_encoder,
                                   coast_deceleration, f'node {node_id}')
        self.sdo = SdoServer(self.store, self._check, self._sdo_write)
        self.rpdo = Pdo(self.store, od.RPDO1_COMMUNICATION, od.RPDO1_MAPPING)
        self.tpdo = TransmitPdo(self.store)
        self._last_tick = now
        self._pending = []                       # frames produced outside receive/tick
        self._late = []                          # (due time, frame): answers given later
        self.settled = False                     # see tick(); the host ticks it sparsely

    # -- introspection (tests and the host) -------------------------------------------------

    @property
    def state(self):
        """Return the CiA 402 power state."""
        return self.device.state

    @property
    def nmt_state(self):
        """Return the NMT state byte as heartbeats carry it, or None before boot-up."""
        return self.nmt.state

    @property
    def slide_position(self):
        """Return where the slide physically is (counts)."""
        return self.device.slide.position

    @property
    def position_actual(self):
        """Return what the encoder reports (0x6064, counts)."""
        return self.device.position_actual

    @property
    def velocity_actual(self):
        """Return the slide velocity (counts/s)."""
        return self.device.slide.velocity

    @property
    def power_cuts(self):
        """Return every power stage cut under a moving slide: [(counts/s, from, to)]."""
        return list(self.device.power_cuts)

    def value(self, index, subindex=0):
        """Return the current value of an object of the dictionary."""
        return self.store.get(index, subindex)

    # -- fault injection ------------------------------------------------------------------

    def inject_fault(self, code, now, persistent=False):
        """Raise a drive fault with the given EMCY error code (persistent: resets fail)."""
        self.settled = False
        self.device.fault(code, persistent)

    def clear_fault_cause(self, now):
        """Remove a persistent fault's cause (a fault reset clears the fault after this)."""
        self.settled = False
        self.device.clear_fault_cause()

    def power_cycle(self, now):
        """Switch the drive off and on: it boots again after the boot delay."""
        self.settled = False
        self._reset(Reset.NODE, now)

    # -- frames in and out ----------------------------------------------------------------

    def receive(self, can_id, data, now):
        """Handle one received frame; return the frames sent in answer, [(can_id, bytes)]."""
        self.settled = False            # what it changed shows at the next tick
        if self.faults.disconnected or self.faults.refuse_boot:
            return []
        data = bytes(data)
        out, self._pending = self._pending, []
        if can_id == od.NMT_COB_ID:
            reset = self.nmt.command(data)
            if reset is not None:
                self._reset(reset, now)
        elif self.nmt.state is None:
            pass
        elif can_id == od.SDO_RX_BASE + self.node_id:
            out += self._on_sdo(data, now)
        elif can_id == od.SYNC_COB_ID:
            if self.tpdo.on_sync():
                out += self._tpdo_frame(self._last_tick)
        elif od.HEARTBEAT_BASE < can_id <= od.HEARTBEAT_BASE + 127:
            self.nmt.on_heartbeat(can_id - od.HEARTBEAT_BASE, now)
        elif can_id == self.rpdo.cob_id and self.nmt.state == od.NMT_OPERATIONAL:
            out += self._on_rpdo(data)
        out += self._pending
        self._pending = []
        return out

    def _snapshot(self):
        device = self.device
        return (device.state, self.store.get(od.STATUSWORD), device.slide.position,
                device.slide.velocity, self.nmt.state)

    def next_due(self):
        """
        Return when this drive next sends by itself, s (inf: never), if :attr:`settled`.

        Its heartbeat, its event-timer TPDO, an answer held back (``sdo_delay``), its boot-up
        message, the expiry of the master's heartbeat: until the first of these, ticks of a
        settled drive change nothing.
        """
        due = [self.nmt.next_due(), self.tpdo.next_due()] + [when for when, _ in self._late]
        if self.nmt.state is None and not (self.faults.refuse_boot or self.faults.disconnected):
            due.append(self.nmt.boot_at + self.faults.boot_delay)
        return min(due)

    def tick(self, now):
        """Advance the drive to time ``now``; return the frames it sends meanwhile."""
        before = self._snapshot()
        out = self._tick(now)
        # Settled: at rest, and this tick changed nothing a further tick could take further.
        self.settled = not self.device.in_motion and self._snapshot() == before
        return out

    def _tick(self, now):
        out, self._pending = self._pending, []
        dt, self._last_tick = max(0.0, now - self._last_tick), now
        if self.faults.refuse_boot or self.faults.disconnected:
            return []
        if self.nmt.state is None:
            if now >= self.nmt.boot_at + self.faults.boot_delay:
                out.append(self.nmt.boot(now))
                self.tpdo.last_time = now
                self.device.booted()
            return out
        # Small steps only while something moves: at rest one step is exact.
        steps = max(1, int(dt / _MOTION_STEP + 0.999999)) if self.device.in_motion else 1
        for _ in range(steps):
            self.device.move(dt / steps)
            self.device.update_statusword()
        if self.nmt.consumer_expired(now):
            if self.nmt.state == od.NMT_OPERATIONAL and self.state not in (
                    State.FAULT, State.FAULT_REACTION_ACTIVE):
                self.device.connection_lost(EMCY_HEARTBEAT)      # by 0x6007
            else:
                self._emergency(EMCY_HEARTBEAT, 0x11)
        out += self._pending
        self._pending = []
        if self._late and self._late[0][0] <= now:
            out += [frame for due, frame in self._late if due <= now]
            self._late = [(due, frame) for due, frame in self._late if due > now]
        if self.nmt.heartbeat_due(now) and not self.faults.silent_heartbeat:
            out.append(self.nmt.heartbeat())
        self.store.put(od.POSITION_ACTUAL_VALUE, 0, self.position_actual)
        if self.tpdo.due(now):
            out += self._tpdo_frame(now)
        return out

    # -- the parts' glue --------------------------------------------------------------------

    def _reset(self, reset, now):
        self.store.reset(*reset.value)
        self.nmt.reboot(now)
        if reset is Reset.NODE:
            self.device.power_off()

    def _emergency(self, code, register):
        self._pending.append((od.EMCY_BASE + self.node_id,
                              struct.pack('<HB5x', code, register)))

    def _check(self, index, subindex, value):
        if index in (od.RPDO1_MAPPING, od.TPDO1_MAPPING) and subindex == 0 and value > 8:
            return 0x06090030
        if index in _PDO_PARAMETERS and self.nmt.state == od.NMT_OPERATIONAL:
            return ABORT_DEVICE_STATE
        return self.device.check(index, subindex, value)

    def _sdo_write(self, index, subindex, value):
        self.device.write(index, subindex, value)
        if index == od.CONSUMER_HEARTBEAT_TIME:
            self.nmt.master_heartbeat = None      # a new consumer time starts afresh

    def _on_sdo(self, data, now):
        if len(data) != 8 or self.nmt.state == od.NMT_STOPPED:
            return []
        if self.faults.dropped_sdo_answers > 0:
            self.faults.dropped_sdo_answers -= 1
            return []
        if struct.unpack_from('<H', data, 1)[0] in self.faults.deaf_objects:
            return []
        answer = self.sdo.answer(data)
        if answer is None:
            return []
        if self.faults.sdo_delay > 0.0:
            # Answered later, from tick(): the request is taken now, the answer comes late.
            self._late.append((now + self.faults.sdo_delay, (od.SDO_TX_BASE + self.node_id,
                                                             answer)))
            return []
        return [(od.SDO_TX_BASE + self.node_id, answer)]

    def _on_rpdo(self, data):
        written = self.rpdo.unpack(data)
        if written is None:
            return [(od.EMCY_BASE + self.node_id, struct.pack('<HB5x', EMCY_PDO_LENGTH, 0x10))]
        # Target first, controlword last: a new set-point must see its target.
        for index, subindex, value in sorted(written, key=lambda w: w[0] == od.CONTROLWORD):
            self.device.write(index, subindex, value)
        return []

    def _tpdo_frame(self, now):
        if self.tpdo.cob_id is None or self.nmt.state != od.NMT_OPERATIONAL \
                or self.faults.frozen_feedback:
            return []
        self.store.put(od.POSITION_ACTUAL_VALUE, 0, self.position_actual)
        return [self.tpdo.frame(now)]
