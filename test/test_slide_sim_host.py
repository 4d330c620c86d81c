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
