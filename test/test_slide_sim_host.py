"""The drives' host: how it keeps bus time when its thread is late (a fake clock, no thread)."""

import struct

from crossstrip_ros.cia402.statemachine import State
from crossstrip_ros.slide_sim.drive import SimulatedDrive
from crossstrip_ros.slide_sim.host import CATCH_UP_STEP, catch_up_step, DriveHost
import pytest

NODE = 1


class FakeBus:
    """Collects what the host sends; hands it the frames a test queues."""

    def __init__(self):
        self.sent, self.queued = [], []

    def send(self, message):
        self.sent.append(message)

    def recv(self, timeout=None):
        return self.queued.pop(0) if self.queued else None


class Clock:
    def __init__(self, now=0.0):
        self.now = now

    def __call__(self):
        return self.now


def message(can_id, data, timestamp):
    import can
    return can.Message(arbitration_id=can_id, data=data, timestamp=timestamp,
                       is_extended_id=False)


@pytest.fixture
def host():
    clock = Clock()
    bus = FakeBus()
    made = DriveHost(bus, [SimulatedDrive(NODE, now=0.0)], period=0.001, clock=clock)
    made._time = clock()            # as start() does, without the thread
    made.clock_source, made.fake_bus = clock, bus
    return made


def test_a_host_on_time_ticks_once_per_period():
    assert catch_up_step(0.0005, 0.001) == 0.001
    assert catch_up_step(0.004, 0.001) == 0.001


def test_a_late_host_ticks_in_longer_steps_up_to_the_bound():
    assert catch_up_step(0.04, 0.001) == pytest.approx(0.005)
    assert catch_up_step(5.0, 0.001) == CATCH_UP_STEP
    # A period longer than the bound is kept.
    assert catch_up_step(5.0, 0.05) == 0.05


def test_a_host_late_by_two_seconds_catches_up_in_few_ticks_and_keeps_the_heartbeats(host):
    host._tick(0.002)
    host.fake_bus.queued.append(message(0x000, bytes([0x01, NODE]), 0.002))   # NMT start
    host._handle(host.fake_bus.recv())
    host.drives[0].store.put(0x1017, 0, 100)          # heartbeat every 100 ms
    ticks = host.ticks
    host._tick_until(2.002)
    # Ticking each millisecond would be 2000 ticks; the late host needs about a hundred.
    assert host.ticks - ticks <= 2.0 / CATCH_UP_STEP + 40
    assert host._time == pytest.approx(2.002)
    beats = [m.timestamp for m in host.fake_bus.sent if m.arbitration_id == 0x700 + NODE
             and m.timestamp > 0.002]
    # The heartbeats went on through the interval, each within one long step of its time.
    spacing = [later - earlier for earlier, later in zip([0.002] + beats, beats + [2.002])]
    assert len(beats) >= 16 and max(spacing) <= 0.1 + CATCH_UP_STEP + 1e-9


def test_a_late_host_moves_the_slide_as_a_punctual_one(host):
    punctual = SimulatedDrive(NODE, now=0.0)
    for drive in (host.drives[0], punctual):
        drive.tick(0.002)
        drive.receive(0x000, bytes([0x01, NODE]), 0.002)
        drive.receive(0x600 + NODE, struct.pack('<BHBi', 0x2F, 0x6060, 0, 1), 0.002)
        for controlword in (0x06, 0x07, 0x0F):
            drive.receive(0x200 + NODE, struct.pack('<Hi', controlword, 0), 0.002)
        drive.receive(0x200 + NODE, struct.pack('<Hi', 0x3F, 3000), 0.002)
        assert drive.state is State.OPERATION_ENABLED
    host._time = 0.002
    host._tick_until(0.8)                 # late: long steps
    now = 0.002
    while now < 0.8 - 1e-12:              # on time: a tick per millisecond
        now = min(now + 0.001, 0.8)
        punctual.tick(now)
    assert host.drives[0].slide_position == pytest.approx(punctual.slide_position, abs=1.0)
    assert host.drives[0].slide_position == pytest.approx(3000)


def _operational_at_rest(host, heartbeat_ms=100, event_timer_ms=10):
    """Start the host's drive (NMT start) with a heartbeat and an event-timer TPDO."""
    drive = host.drives[0]
    host._tick(0.002)
    host._handle(message(0x000, bytes([0x01, NODE]), 0.002))          # NMT start
    drive.store.put(0x1017, 0, heartbeat_ms)
    drive.store.put(0x1800, 2, 255)
    drive.store.put(0x1800, 5, event_timer_ms)
    host._tick_until(0.004)                                            # settles
    return drive


def _run_on_time(host, end):
    """Tick as the host's thread does when it is never late: to each wake, up to ``end``."""
    while host._time < end - 1e-12:
        host._tick_until(min(host._next_wake(), end))


def _timed_frames(frames, since):
    return [(m.arbitration_id, round(m.timestamp, 6)) for m in frames if m.timestamp > since]


def test_a_host_at_rest_ticks_only_when_a_frame_is_due_and_sends_what_a_punctual_one_does(host):
    drive = _operational_at_rest(host)
    assert drive.settled and host._quiet_until() == pytest.approx(
        min(drive.tpdo.last_time + 0.010, drive.nmt.last_heartbeat + 0.100))
    punctual = DriveHost(FakeBus(), [SimulatedDrive(NODE, now=0.0)], period=0.001,
                         clock=Clock())
    punctual._time = 0.0
    _operational_at_rest(punctual)
    punctual._quiet_until = lambda: None              # ticked every period, as before
    ticks = host.ticks
    for each in (host, punctual):
        _run_on_time(each, 1.004)
    # A TPDO every 10 ms and a heartbeat every 100 ms: about 110 ticks, not 1000.
    assert host.ticks - ticks <= 115 and punctual.ticks - ticks >= 990
    ours, theirs = (_timed_frames(h.fake_bus.sent if h is host else h.bus.sent, 0.004)
                    for h in (host, punctual))
    assert len(ours) == len(theirs) >= 100
    for (our_id, our_time), (their_id, their_time) in zip(ours, theirs):
        assert our_id == their_id and our_time == pytest.approx(their_time, abs=0.001 + 1e-9)


def test_a_host_at_rest_sleeps_at_most_the_quiet_limit(host):
    from crossstrip_ros.slide_sim.host import QUIET_LIMIT
    _operational_at_rest(host, heartbeat_ms=0, event_timer_ms=0)      # nothing timed
    assert host._quiet_until() == float('inf')
    assert host._next_wake() == pytest.approx(host._time + QUIET_LIMIT)


def test_a_frame_wakes_a_host_at_rest_and_the_slide_moves_as_on_a_punctual_one(host):
    drive = _operational_at_rest(host)
    punctual = SimulatedDrive(NODE, now=0.0)
    punctual.tick(0.002)
    punctual.receive(0x000, bytes([0x01, NODE]), 0.002)
    punctual.store.put(0x1017, 0, 100)
    for each, at in ((drive, host._time), (punctual, host._time)):
        each.receive(0x600 + NODE, struct.pack('<BHBi', 0x2F, 0x6060, 0, 1), at)
    _run_on_time(host, 0.05)                          # quiet again by then
    for controlword in (0x06, 0x07, 0x0F):
        frame = message(0x200 + NODE, struct.pack('<Hi', controlword, 0), host._time)
        host._handle(frame)
        assert host._next_wake() == pytest.approx(host._time + 0.001)
        host._tick_until(host._time + 0.001)
        punctual.receive(0x200 + NODE, struct.pack('<Hi', controlword, 0), frame.timestamp)
    assert drive.state is State.OPERATION_ENABLED
    start = host._time
    host._handle(message(0x200 + NODE, struct.pack('<Hi', 0x3F, 3000), start))
    punctual.receive(0x200 + NODE, struct.pack('<Hi', 0x3F, 3000), start)
    now = 0.002
    while now < start - 1e-12:
        now = min(now + 0.001, start)
        punctual.tick(now)
    _run_on_time(host, 0.8)
    while now < 0.8 - 1e-12:
        now = min(now + 0.001, 0.8)
        punctual.tick(now)
    assert drive.slide_position == pytest.approx(punctual.slide_position, abs=1.0)
    assert drive.slide_position == pytest.approx(3000)
