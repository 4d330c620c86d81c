"""
What canopen's receive thread hands one axis: the frames as plain values, under a lock.

canopen runs our receive callbacks on python-can's Notifier thread, which must never wait and
must not touch what the control cycle owns. So the callbacks here only store what arrived --
each TPDO as a sample stamped with its bus time and with the bus's clock (:class:`BusClock`),
the heartbeat's NMT state, the EMCYs, the frames that could not be read -- and the control
cycle takes it all once per step (:meth:`AxisInbox.take`) and judges it as the axis's own.
Two events tell the axis's SDO worker of a boot-up message and of NMT operational.
"""

from collections import deque
import struct
import threading
import time
from typing import NamedTuple, Optional

from crossstrip_ros.cia402 import objects as od
from crossstrip_ros.cia402.statemachine import decode_state, State
from crossstrip_ros.driver.supervision import frame_time, LinkTimes

MAX_SAMPLES = 1024      # TPDOs kept between two takes (5 s of 5 ms TPDOs); older ones go
EMCY_LENGTH = 8         # CiA 301: error code (2), error register (1), vendor data (5)


class TpdoSample(NamedTuple):
    """One TPDO as it arrived."""

    statusword: int
    position: int           # counts
    bus_time: float         # the frame's timestamp (s, the interface's clock)
    clock_time: float       # the same instant on the bus's BusClock (whole-bus gaps cut)
    arrival: float          # time.monotonic() at its arrival


class Heard(NamedTuple):
    """What the inbox held at one take: the control cycle's copy."""

    samples: tuple                  # TpdoSample, oldest first
    emcys: tuple                    # (code, register), in order
    statusword: Optional[int]
    position: Optional[int]         # counts
    nmt_state: Optional[int]
    link: LinkTimes
    last_arrival: Optional[float]   # time.monotonic() of the latest frame
    restarted: bool                 # a boot-up came that was not our reset's
    state_after_reset: Optional[State]   # the CiA 402 state of the first TPDO after it
    unreadable: tuple               # frames that could not be read, in words


class AxisInbox:
    """
    The receive side of one axis: written by the Notifier thread, taken by the cycle.

    ``on_tpdo``, ``on_heartbeat`` and ``on_emcy`` are canopen's callbacks (Notifier thread);
    ``take`` and the boot marks are the control cycle's, ``reset_going_out`` the SDO worker's.
    """

    def __init__(self, joint, node_id, nmt, bus_clock, sync_count, clock=time.monotonic):
        self.joint = joint
        self.node_id = node_id
        self._nmt = nmt                 # canopen's NMT of the node: the heartbeat's timestamp
        self._bus_clock = bus_clock
        self._sync_count = sync_count
        self._clock = clock
        self.bootup = threading.Event()     # a boot-up message came (the SDO worker waits)
        self.started = threading.Event()    # the drive said NMT operational (ditto)
        self._lock = threading.Lock()
        self._samples = deque(maxlen=MAX_SAMPLES)
        self._emcys = deque()
        self._unreadable = deque(maxlen=16)
        self._statusword = self._position = self._nmt_state = None
        self._link = LinkTimes()
        self._last_arrival = None
        self._reset_sent = False        # our NMT reset of this boot went out
        self._operational = False       # the cycle took the boot as done
        self._restarted = False
        self._state_after_reset = None

    # -- the Notifier thread: store only ------------------------------------------------------

    def on_tpdo(self, pdo):
        """Take TPDO1 (statusword, position actual)."""
        arrival = self._clock()
        if len(pdo.data) * 8 < pdo.length:
            with self._lock:
                self._unreadable.append(f'a TPDO of {len(pdo.data)} bytes ({pdo.length // 8} '
                                        f'mapped)')
            return
        statusword = pdo[od.STATUSWORD].raw
        position = pdo[od.POSITION_ACTUAL_VALUE].raw
        when = frame_time(pdo.timestamp, arrival)
        with self._lock:
            clock_time = self._bus_clock.at(when)
            self._samples.append(TpdoSample(statusword, position, when, clock_time, arrival))
            self._statusword, self._position = statusword, position
            self._last_arrival = arrival
            self._link = self._link.heard(clock_time, feedback=True, syncs=self._sync_count())
            if self._reset_sent and self._state_after_reset is None:
                self._state_after_reset = decode_state(statusword)

    def on_heartbeat(self, state):
        """Take a heartbeat (or boot-up) of the drive."""
        arrival = self._clock()
        when = frame_time(self._nmt.timestamp, arrival)
        with self._lock:
            clock_time = self._bus_clock.at(when)
            self._link = self._link.heard(clock_time, heartbeat=True)
            self._last_arrival = arrival
            self._nmt_state = state
            if state == od.NMT_BOOT_UP and (self._operational or not self._reset_sent):
                self._restarted = True      # not our reset: the drive restarted by itself
        if state == od.NMT_BOOT_UP:
            self.bootup.set()
        elif state == od.NMT_OPERATIONAL:
            self.started.set()

    def on_emcy(self, can_id, data, timestamp):
        """
        Take a frame on the drive's EMCY COB-ID, read here (not by canopen's consumer).

        canopen's consumer raises on a frame it cannot unpack and only logs it; one that is
        not 8 bytes long is kept here as unreadable, for the cycle to report.
        """
        arrival = self._clock()
        data = bytes(data)
        with self._lock:
            self._link = self._link.heard(self._bus_clock.at(frame_time(timestamp, arrival)))
            self._last_arrival = arrival
            if len(data) != EMCY_LENGTH:
                shown = ' '.join(f'{byte:02X}' for byte in data) or 'no data'
                self._unreadable.append(f'an EMCY frame of {len(data)} bytes ({shown}; CiA 301 '
                                        f'EMCY has {EMCY_LENGTH})')
                return
            code, register = struct.unpack_from('<HB', data)
            self._emcys.append((code, register))

    # -- the SDO worker -----------------------------------------------------------------------

    def reset_going_out(self):
        """Say that our NMT reset is about to go out (a boot-up after it is ours)."""
        with self._lock:
            self._reset_sent = True

    # -- the control cycle --------------------------------------------------------------------

    def begin_boot(self):
        """Begin a boot: no reset sent yet, the state after it unknown."""
        with self._lock:
            self._reset_sent = False
            self._operational = False
            self._state_after_reset = None

    def mark_operational(self):
        """Mark the boot done: a boot-up from now on is a restart of the drive's own."""
        with self._lock:
            self._operational = True

    def take(self):
        """Return what arrived since the last call (samples, EMCYs) and the latest values."""
        with self._lock:
            heard = Heard(tuple(self._samples), tuple(self._emcys), self._statusword,
                          self._position, self._nmt_state, self._link, self._last_arrival,
                          self._restarted, self._state_after_reset, tuple(self._unreadable))
            self._samples.clear()
            self._emcys.clear()
            self._unreadable.clear()
            self._restarted = False
        return heard
