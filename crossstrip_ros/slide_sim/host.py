"""
Run simulated drives on a python-can bus in real time, keeping bus time honestly.

The drives are pure functions of frames and time (:class:`SimulatedDrive`); the host is the
thread that feeds them. Its clock is the bus's: every received frame is handled at its own
timestamp, after the drives were ticked up to it, and every frame a drive sends carries the
time at which the drive sent it. So when this thread is late -- other work in the process, a
busy machine -- it catches up: the queued frames are handled in order at their own times, the
drives tick through the missed interval at the tick period, and what they would have sent
then goes out stamped with those times. A drive whose host was late therefore neither misses
the master's heartbeats nor looks silent to a master that judges silence by timestamps.

Catching up costs what running did, so a host that is late because its process is short of
CPU would fall further behind for ever, answering every frame later (seconds, then never).
Behind by more than a couple of periods, it catches up in longer steps (up to
``CATCH_UP_STEP``): fewer ticks, the same motion (a drive integrates a long tick in its own
small steps), a frame at most a step later than its due time -- as a real drive whose CPU was
busy. Its lag then stays bounded, and a late frame is answered within a few steps.

While every drive is settled (at rest, and its last tick changed nothing), ticks between its
timed frames would change nothing either: the host then sleeps until the first heartbeat,
event-timer TPDO or held-back answer is due (or a frame comes), at most ``QUIET_LIMIT``, and
ticks once. An idle testbed's drives thus cost about a hundred wake-ups a second, not a
thousand; a moving or changing drive is ticked every period as before.
"""

import logging
import math
import threading
import time

import can
from crossstrip_ros.slide_sim.drive import DEFAULT_EDS, SimulatedDrive

_LOG = logging.getLogger(__name__)

CATCH_UP_STEP = 0.02        # s: the longest tick of a late host (the heartbeats' test period)
QUIET_LIMIT = 0.01          # s: the longest sleep of a host whose drives are all settled


def catch_up_step(behind, period):
    """Return the next tick's length when the drives are ``behind`` s behind their clock."""
    return min(max(period, behind / 8.0), max(period, CATCH_UP_STEP))


class DriveHost:
    """
    A thread that connects :class:`SimulatedDrive` objects to one python-can bus.

    It delivers every received frame to every drive, advances them every ``period`` seconds
    and sends what they answer. Fault injection from another thread goes through :meth:`locked`
    so it never interleaves with a frame or a tick.

    Parameters
    ----------
    bus : can.BusABC
        The bus, owned by the caller (closed by them after :meth:`stop`). A virtual bus should
        be opened with ``preserve_timestamps=True``, so that the stamps the drives put on their
        frames reach the other end.
    drives : list of SimulatedDrive
    period : float
        Tick period, s.
    clock : callable
        The clock frames are stamped with (python-can stamps with ``time.time``).

    """

    def __init__(self, bus, drives, period=0.001, clock=time.time):
        self.bus = bus
        self.drives = list(drives)
        self.period = period
        self.clock = clock
        self.late = 0.0                # the longest time the host was behind, s
        self.ticks = 0                 # ticks run (a late host runs fewer, longer ones)
        self.listeners = []            # called with the drives' time after every tick
        self._lock = threading.RLock()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name='slide-sim', daemon=True)
        self._time = None              # the drives' time: the last instant they were ticked to
        self.error = None

    def start(self):
        """Start the drives' thread; return self."""
        self._time = self.clock()
        self._thread.start()
        return self

    def stop(self, timeout=2.0):
        """Stop the thread (the bus stays open)."""
        self._stop.set()
        self._thread.join(timeout)

    def __enter__(self):
        return self.start()

    def __exit__(self, *exc):
        self.stop()

    def locked(self):
        """Return the lock that serialises access to the drives (use as a context manager)."""
        return self._lock

    def now(self):
        """Return the drives' clock, s."""
        return self.clock()

    def _send(self, frames, when):
        for can_id, data in frames:
            try:
                self.bus.send(can.Message(arbitration_id=can_id, data=data, timestamp=when,
                                          is_extended_id=False))
            except can.CanError as error:
                _LOG.warning('slide_sim could not send 0x%03X: %s', can_id, error)

    def _quiet_until(self):
        """Return until when ticks would change nothing (every drive settled), else None."""
        if not all(drive.settled for drive in self.drives):
            return None
        return min((drive.next_due() for drive in self.drives), default=math.inf)

    def _tick_until(self, when):
        """Tick the drives up to ``when`` (in steps of the period, longer when late or quiet)."""
        while True:
            step = catch_up_step(when - self._time, self.period)
            quiet = self._quiet_until()
            if quiet is not None:
                step = max(step, quiet - self._time)    # at rest one step is exact
            if self._time + step > when:
                break
            self._tick(self._time + step)
            self.ticks += 1
        if when > self._time:
            self._tick(when)
            self.ticks += 1

    def _tick(self, when):
        self._time = when
        for drive in self.drives:
            self._send(drive.tick(when), when)
        for listener in self.listeners:
            listener(when)

    def _handle(self, message):
        if message.is_error_frame or message.is_remote_frame or message.is_extended_id:
            return
        # A frame stamped before the drives' present (it waited in the queue while they ran)
        # is handled now: their time never runs backwards.
        when = max(message.timestamp or self.clock(), self._time)
        self.late = max(self.late, self.clock() - when)
        self._tick_until(when)
        for drive in self.drives:
            self._send(drive.receive(message.arbitration_id, message.data, when), when)

    def _next_wake(self):
        """Return when the thread must tick next: a period on, or later while all is quiet."""
        quiet = self._quiet_until()
        if quiet is None:
            return self._time + self.period
        # Fault injection from other threads changes a settled drive without a frame: it
        # shows within QUIET_LIMIT.
        return max(self._time + self.period, min(quiet, self._time + QUIET_LIMIT))

    def _run(self):
        try:
            while not self._stop.is_set():
                wake = self._next_wake()
                message = self.bus.recv(timeout=max(0.0, wake - self.clock()))
                with self._lock:
                    while message is not None:
                        self._handle(message)
                        message = self.bus.recv(timeout=0.0)
                    now = self.clock()
                    self.late = max(self.late, now - wake)
                    self._tick_until(now)
        except Exception as error:      # noqa: B902 - reported to the owner, never silent
            self.error = error
            _LOG.exception('slide_sim thread stopped')


class VirtualDrives:
    """
    Simulated slide drives running on an in-process virtual CAN channel.

    Parameters
    ----------
    channel : str
        The python-can virtual channel (the master opens the same one).
    node_ids : sequence of int
    positions : sequence of int, optional
        Slide positions at power-on, counts (0 each by default).
    eds : str or sequence of str
        The drives' dictionary, or one per drive.
    absolute_encoder : bool
        The drives' encoders keep their readings through a power cycle.

    """

    def __init__(self, channel, node_ids=(1, 2), positions=None, eds=DEFAULT_EDS,
                 absolute_encoder=False):
        positions = positions or [0] * len(node_ids)
        dictionaries = [eds] * len(node_ids) if isinstance(eds, str) else list(eds)
        self.channel = channel
        self.bus = can.Bus(interface='virtual', channel=channel, preserve_timestamps=True)
        now = time.time()
        self.drives = [SimulatedDrive(node_id, dictionary, position, now=now,
                                      absolute_encoder=absolute_encoder)
                       for node_id, dictionary, position in zip(node_ids, dictionaries,
                                                                positions)]
        self.host = DriveHost(self.bus, self.drives).start()

    def locked(self):
        """Return the lock that keeps fault injection apart from the drives' thread."""
        return self.host.locked()

    def now(self):
        """Return the drives' clock, s."""
        return self.host.now()

    def close(self):
        """Stop the drives and close their bus."""
        self.host.stop()
        self.bus.shutdown()
