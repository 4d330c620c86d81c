"""The CANopen master against simulated drives on a virtual CAN channel, frames asserted."""

import struct
import time

import can
from crossstrip_ros.cia402.statemachine import State
from crossstrip_ros.driver import AxisConfig, MasterConfig, SlideMaster
from crossstrip_ros.driver.master import BusError, open_bus
from crossstrip_ros.slide_sim import DEFAULT_EDS, DriveHost, SimulatedDrive
from helpers import wait_until
import pytest

FAST = {'heartbeat_period': 0.02, 'heartbeat_timeout': 0.12, 'consumer_timeout': 0.12,
        'feedback_period': 0.005, 'stale_timeout': 0.08, 'boot_timeout': 0.3,
        'boot_retries': 1, 'sdo_timeout': 0.25, 'homing_timeout': 5.0}


def axes(eds=DEFAULT_EDS, **overrides):
    q1 = {'joint': 'q1', 'node_id': 1, 'eds': eds, 'counts_per_meter': 1e6,
          'limits': (-0.004, 0.004), 'velocity': 0.02, 'acceleration': 0.5, 'deceleration': 0.5}
    q2 = dict(q1, joint='q2', node_id=2, offset=0.035, limits=(0.020, 0.050))
    q1.update(overrides.get('q1', {}))
    q2.update(overrides.get('q2', {}))
    return (AxisConfig(**q1), AxisConfig(**q2))


class Rig:
    """Two simulated drives on a host, the master on its own bus, a recorder."""

    def __init__(self, channel, recorder, home_on_start=True, axis_configs=None,
                 before_start=None, **master):
        self.recorder = recorder
        self.sim_bus = can.Bus(interface='virtual', channel=channel)
        now = time.monotonic()
        self.drives = [SimulatedDrive(1, now=now, position=1500),
                       SimulatedDrive(2, now=now, position=-4000)]
        self.host = DriveHost(self.sim_bus, self.drives).start()
        self.config = MasterConfig(axes=axis_configs or axes(), can_channel=channel,
                                   **dict(FAST, **master))
        self.bus = can.Bus(interface='virtual', channel=channel)
        self.master = SlideMaster(self.config, bus=self.bus, home_on_start=home_on_start)
        self.events = []
        if before_start:
            before_start(self)
        self.master.start()

    def step(self):
        self.events += self.master.step()

    def until(self, predicate, timeout=3.0):
        return wait_until(predicate, timeout, self.step)

    def ready(self):
        assert self.until(lambda: self.master.status == 'ready'), self.master.describe()
        return self

    def close(self):
        if self.master.status != 'stopped':
            self.master.shutdown()
        self.bus.shutdown()
        self.host.stop()
        self.sim_bus.shutdown()


@pytest.fixture
def rig(channel, recorder):
    rigs = []

    def make(**kwargs):
        rigs.append(Rig(channel, recorder, **kwargs))
        return rigs[-1]

    yield make
    for made in rigs:
        made.close()


def sdo_writes(recorder, node_id):
    """Return the (index, subindex, value) of every SDO download request to a node."""
    writes = []
    for _, _, data in recorder.snapshot(0x600 + node_id):
        if data[0] & 0xE0 == 0x20:
            size = 4 - (data[0] >> 2 & 3)
            index, subindex = struct.unpack_from('<HB', data, 1)
            writes.append((index, subindex, int.from_bytes(data[4:4 + size], 'little',
                                                           signed=False)))
    return writes


def test_boot_configures_the_drives_over_sdo(rig):
    setup = rig().ready()
    expected = [
        (0x1017, 0, 20),                      # heartbeat producer 20 ms
        (0x1016, 1, 127 << 16 | 120),         # consume the master's (node 127) within 120 ms
        (0x1400, 1, 0x80000201), (0x1400, 2, 255), (0x1600, 0, 0),
        (0x1600, 1, 0x60400010), (0x1600, 2, 0x607A0020), (0x1600, 0, 2), (0x1400, 1, 0x201),
        (0x1800, 1, 0x80000181), (0x1800, 2, 255), (0x1800, 5, 5), (0x1A00, 0, 0),
        (0x1A00, 1, 0x60410010), (0x1A00, 2, 0x60640020), (0x1A00, 0, 2), (0x1800, 1, 0x181),
        (0x6081, 0, 20000), (0x6083, 0, 500000), (0x6084, 0, 500000),
        (0x607D, 1, (-4000) & 0xFFFFFFFF), (0x607D, 2, 4000),
        (0x6098, 0, 35), (0x6099, 1, 2000), (0x6099, 2, 500), (0x609A, 0, 50000),
        (0x6060, 0, 1),
        (0x6060, 0, 6), (0x6060, 0, 1),       # homing, then back to profile position
    ]
    assert sdo_writes(setup.recorder, 1) == expected
    nmt = [data for _, _, data in setup.recorder.snapshot(0x000)]
    assert nmt[:4] == [bytes([0x82, 1]), bytes([0x82, 2]), bytes([0x01, 1]), bytes([0x01, 2])] \
        or sorted(nmt[:4]) == sorted([bytes([0x82, 1]), bytes([0x82, 2]), bytes([0x01, 1]),
                                      bytes([0x01, 2])])
    assert setup.recorder.snapshot(0x77F)[0][2] == b'\x05'      # the master's heartbeat
    assert all(drive.state is State.OPERATION_ENABLED for drive in setup.drives)
    # Homed on the current position: q1 reads 0 m (offset 0), q2 its offset 0.035 m.
    assert [axis.feedback()[1] for axis in setup.master.axes] == [0.0, 0.035]


def test_move_sends_target_counts_with_the_set_point_handshake(rig):
    setup = rig().ready()
    start = len(setup.recorder.snapshot(0x201))
    assert setup.master.move({'q1': 0.0025, 'q2': 0.040}) == (True, '')
    assert setup.until(lambda: all(abs(d.position_actual - t) == 0 for d, t in
                                   zip(setup.drives, (2500, 5000))) and all(
        axis.statusword & 0x0400 for axis in setup.master.axes))
    q1_frames = [data for _, _, data in setup.recorder.snapshot(0x201)[start:]]
    assert q1_frames[:2] == [struct.pack('<Hi', 0x3F, 2500), struct.pack('<Hi', 0x2F, 2500)]
    q2_frames = [data for _, _, data in setup.recorder.snapshot(0x202)]
    assert struct.pack('<Hi', 0x3F, 5000) in q2_frames
    positions = [axis.feedback()[1] for axis in setup.master.axes]
    assert positions == pytest.approx([0.0025, 0.040], abs=1e-12)


@pytest.mark.parametrize('command, reason', [
    ({'q1': 0.0041}, 'outside its limits'),
    ({'q1': float('nan')}, 'not a finite number'),
    ({'q3': 0.001}, "unknown joint 'q3'"),
    ({'q2': 0.019}, 'outside its limits'),
])
def test_bad_commands_are_rejected_not_clamped(rig, command, reason):
    setup = rig().ready()
    before = len(setup.recorder.snapshot(0x201)) + len(setup.recorder.snapshot(0x202))
    accepted, message = setup.master.move(command)
    assert not accepted and reason in message
    time.sleep(0.02)
    assert len(setup.recorder.snapshot(0x201)) + len(setup.recorder.snapshot(0x202)) == before


def test_motion_is_refused_until_ready(rig):
    setup = rig()
    accepted, message = setup.master.move({'q1': 0.001})
    assert not accepted and 'starting' in message
    setup.ready()


def assert_tripped(setup, reason, timeout=1.0):
    """Both axes quick-stopped, fault reported, motion refused; return the detection delay."""
    start = time.monotonic()
    assert setup.until(lambda: setup.master.status == 'fault', timeout), setup.master.describe()
    delay = time.monotonic() - start
    assert reason in setup.master.fault
    assert any(level == 'error' and reason in text for level, text in setup.events)
    for node in (1, 2):
        # Each axis still enabled got a quick stop (controlword 0x0002) on the bus.
        assert wait_until(lambda: struct.pack('<H', 0x02) in [
            d[:2] for _, _, d in setup.recorder.snapshot(0x200 + node)]
            or setup.drives[node - 1].state is not State.OPERATION_ENABLED, 0.5)
        assert wait_until(lambda: setup.drives[node - 1].state is not State.OPERATION_ENABLED,
                          0.5)
    accepted, message = setup.master.move({'q1': 0.001})
    assert not accepted and 'call recover' in message
    return delay


def assert_recovers(setup):
    assert setup.master.recover()[0]
    setup.ready()
    assert setup.master.move({'q1': -0.001})[0]
    assert setup.until(lambda: setup.drives[0].position_actual == -1000)


def test_drive_fault_emcy(rig):
    setup = rig().ready()
    with setup.host.locked():
        setup.drives[1].inject_fault(0x2310, setup.host.now())
    assert assert_tripped(setup, 'q2: drive reported EMCY 0x2310 continuous over-current') < 0.1
    assert setup.drives[0].state is State.QUICK_STOP_ACTIVE
    assert_recovers(setup)


# (drive, fault switch, reason, detection bound s, command that makes it show)
FAULT_SWITCHES = {
    'heartbeat loss': (0, 'silent_heartbeat', 'q1: heartbeat lost', 0.25, None),
    'stale feedback': (1, 'frozen_feedback', 'q2: feedback stale', 0.2, None),
    'following error': (0, 'stalled', 'EMCY 0x8611 following error', 1.0, {'q1': 0.004}),
}


@pytest.mark.parametrize('kind', sorted(FAULT_SWITCHES))
def test_fault_switches(rig, kind):
    drive, switch, reason, bound, command = FAULT_SWITCHES[kind]
    setup = rig().ready()
    with setup.host.locked():
        setattr(setup.drives[drive].faults, switch, True)
    if command:
        assert setup.master.move(command)[0]
    assert assert_tripped(setup, reason) < bound
    with setup.host.locked():
        setattr(setup.drives[drive].faults, switch, False)
    assert_recovers(setup)


def test_a_drive_that_never_boots_is_named(rig):
    def silence(made):
        made.drives[1].faults.refuse_boot = True

    setup = rig(before_start=silence)
    assert_tripped(setup, 'q2: drive node 2 did not answer: no boot-up message', timeout=2.0)
    with setup.host.locked():
        setup.drives[1].faults.refuse_boot = False
        setup.drives[1].power_cycle(setup.host.now())
    assert_recovers(setup)


def test_sdo_timeout_during_configuration(rig):
    def deafen(made):
        made.drives[0].faults.deaf_objects.add(0x1017)

    setup = rig(before_start=deafen)
    assert_tripped(setup, 'q1 (node 1): writing 0x1017:00 (Producer heartbeat time) timed out '
                          '(No SDO response received; SDO timeout 0.25 s)')
    with setup.host.locked():
        setup.drives[0].faults.deaf_objects.clear()
    assert_recovers(setup)


def test_a_drive_that_boots_but_answers_no_sdo(rig):
    def drop(made):
        made.drives[0].faults.dropped_sdo_answers = 1000

    setup = rig(before_start=drop)
    assert_tripped(setup, 'q1: drive node 1 sent its boot-up message but does not answer SDO '
                          'requests', timeout=2.0)


def test_one_lost_sdo_answer_after_boot_up_is_retried(rig):
    def drop(made):
        made.drives[1].faults.dropped_sdo_answers = 1

    rig(before_start=drop).ready()


def test_sdo_abort_is_reported_with_its_meaning(rig):
    setup = rig(axis_configs=axes(q2={'homing_method': 1}))
    assert_tripped(setup, 'q2 (node 2): writing 1 to 0x6098:00 (Homing method) failed: SDO abort '
                          '0x06090030: Value range of parameter exceeded')


def test_missing_mandatory_object_is_named(tmp_path, channel):
    text = open(DEFAULT_EDS).read().replace('[6064]', '[6F64]').replace('=0x6064', '=0x6F64')
    eds = tmp_path / 'no_position.eds'
    eds.write_text(text)
    bus = can.Bus(interface='virtual', channel=channel)
    try:
        with pytest.raises(ValueError, match=r'lacks the mandatory object 0x6064 '
                                             r'\(position actual value\)'):
            SlideMaster(MasterConfig(axes=axes(eds=str(eds)), **FAST), bus=bus)
    finally:
        bus.shutdown()


def test_missing_optional_object_is_skipped_with_one_warning(rig, tmp_path, caplog):
    text = open(DEFAULT_EDS).read().replace('[6084]', '[6F84]').replace('=0x6084', '=0x6F84')
    eds = tmp_path / 'no_deceleration.eds'
    eds.write_text(text)
    setup = rig(axis_configs=axes(q1={'eds': str(eds)})).ready()
    warnings = setup.master.axes[0].warnings
    assert warnings == ["q1: the drive's dictionary lacks 0x6084:00; not configured"]
    assert (0x6084, 0, 500000) not in sdo_writes(setup.recorder, 1)
    assert setup.master.recover()[0]
    setup.ready()
    assert setup.master.axes[0].warnings == warnings          # still one warning


def test_silent_master_makes_the_drives_fault_within_the_consumer_time(rig):
    setup = rig().ready()
    setup.master._heartbeat.stop()                             # as if the process died
    start = time.monotonic()
    assert wait_until(lambda: all(d.state in (State.FAULT, State.FAULT_REACTION_ACTIVE)
                                  for d in setup.drives), 1.0)
    assert time.monotonic() - start < 0.12 + 0.05

    def heartbeat_emcys():
        return [data[:2] for node in (1, 2) for _, _, data in setup.recorder.snapshot(0x80 + node)
                if data[:2] == struct.pack('<H', 0x8130)]

    assert wait_until(lambda: len(heartbeat_emcys()) == 2, 0.5), heartbeat_emcys()


def test_shutdown_stops_and_disables_the_drives(rig):
    setup = rig().ready()
    setup.master.move({'q1': 0.004})
    time.sleep(0.05)
    mark = time.monotonic()
    setup.master.shutdown()
    frames = [(i, d) for t, i, d in setup.recorder.snapshot() if t >= mark]
    q1 = [d[:2] for i, d in frames if i == 0x201]
    assert q1[0] == struct.pack('<H', 0x02) and q1[-1] == struct.pack('<H', 0x00)
    assert (0x000, bytes([0x80, 1])) in frames and (0x000, bytes([0x80, 2])) in frames
    assert wait_until(lambda: all(d.state is State.SWITCH_ON_DISABLED for d in setup.drives), 0.5)
    time.sleep(0.15)                                          # past the consumer time
    assert all(d.state is State.SWITCH_ON_DISABLED for d in setup.drives)


def test_an_interface_that_does_not_exist_is_one_clear_error():
    with pytest.raises(BusError) as error:
        open_bus('socketcan', 'can_that_is_not_there', 1000000)
    assert str(error.value).startswith("cannot open CAN interface 'socketcan' channel "
                                       "'can_that_is_not_there'")
    assert '\n' not in str(error.value)
    with pytest.raises(BusError):
        open_bus('no_such_interface', 'x', 1000000)


def test_feedback_on_sync(rig):
    setup = rig(feedback_sync=True).ready()
    assert (0x1800, 2, 1) in sdo_writes(setup.recorder, 1)           # transmission type: SYNC
    assert all((0x1800, 5, 5) not in sdo_writes(setup.recorder, n) for n in (1, 2))
    assert wait_until(lambda: len(setup.recorder.snapshot(0x080)) > 10, 1.0)
    assert all(data == b'' for _, _, data in setup.recorder.snapshot(0x080))
    assert setup.master.move({'q2': 0.021})[0]
    assert setup.until(lambda: setup.master.axes[1].feedback()[1] == pytest.approx(0.021))


def test_random_can_traffic_kills_nothing(rig, channel):
    import random
    setup = rig().ready()
    rng = random.Random(7)
    noise = can.Bus(interface='virtual', channel=channel)
    try:
        frames = []
        for _ in range(400):                                    # ids nobody uses
            frames.append(can.Message(arbitration_id=rng.choice(
                [*range(0x300, 0x380), *range(0x480, 0x500), 0x7E5]), data=bytes(
                rng.randrange(256) for _ in range(rng.randrange(9))), is_extended_id=False))
        for can_id, lengths in ((0x181, range(6)), (0x182, range(6)), (0x701, [0]),
                                (0x702, [0]), (0x81, range(3)), (0x82, range(3))):
            for length in lengths:                              # known ids, wrong lengths
                frames.append(can.Message(arbitration_id=can_id, data=bytes(length),
                                          is_extended_id=False))
        frames += [can.Message(is_error_frame=True) for _ in range(50)]
        frames += [can.Message(arbitration_id=0x3A5, data=b'\x55' * 8, is_extended_id=False)
                   for _ in range(2000)]                        # a burst
        rng.shuffle(frames)
        for frame in frames:
            noise.send(frame)
        assert setup.until(lambda: setup.master.error_frames.count >= 50, 2.0)
        time.sleep(0.1)
        setup.step()
        assert setup.master.status == 'ready', setup.master.describe()
        assert setup.master.move({'q1': -0.0035, 'q2': 0.049})[0]
        assert setup.until(lambda: setup.drives[0].position_actual == -3500)
    finally:
        noise.shutdown()
    # Whatever arrived, every target the drives received was within the joint limits.
    for node, (low, high) in ((1, (-4000, 4000)), (2, (-15000, 15000))):
        targets = [struct.unpack('<Hi', d)[1] for _, _, d in setup.recorder.snapshot(0x200 + node)
                   if len(d) == 6]
        assert targets and all(low <= t <= high for t in targets)
