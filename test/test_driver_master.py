"""The CANopen master against simulated drives on a virtual CAN channel, frames asserted."""

import random
import struct
import time

import can
from crossstrip_ros.canbus import BusError, open_bus
from crossstrip_ros.cia402.statemachine import State
from crossstrip_ros.driver import MasterConfig, SlideMaster
from crossstrip_ros.driver.state import DriverState
from crossstrip_ros.slide_sim import DEFAULT_EDS
from crossstrip_testing import FAST_MASTER, sdo_writes, slide_axes
import pytest

FAULT, READY = DriverState.FAULT, DriverState.READY


def test_boot_configures_the_drives_over_sdo(rig):
    setup = rig(positions=(1500, -4000)).ready()
    expected = [
        (0x1017, 0, 20),                      # heartbeat producer 20 ms
        (0x1016, 1, 127 << 16 | 300),         # consume the master's (node 127) within 300 ms
        (0x1400, 1, 0x80000201), (0x1400, 2, 255), (0x1600, 0, 0),
        (0x1600, 1, 0x60400010), (0x1600, 2, 0x607A0020), (0x1600, 0, 2), (0x1400, 1, 0x201),
        (0x1800, 1, 0x80000181), (0x1800, 2, 255), (0x1800, 5, 5), (0x1A00, 0, 0),
        (0x1A00, 1, 0x60410010), (0x1A00, 2, 0x60640020), (0x1A00, 0, 2), (0x1800, 1, 0x181),
        (0x6081, 0, 20000), (0x6083, 0, 500000), (0x6084, 0, 500000),
        (0x607D, 1, (-4000) & 0xFFFFFFFF), (0x607D, 2, 4000),
        (0x6098, 0, 35), (0x6099, 1, 2000), (0x6099, 2, 500), (0x609A, 0, 50000),
        (0x6085, 0, 500000),                      # quick stop deceleration 0.5 m/s^2
        (0x605A, 0, 6),                           # a quick stop brakes, then holds
        (0x605E, 0, 2),                           # a fault brakes on the quick stop ramp
        (0x6007, 0, 1),                           # losing our heartbeat is a fault
        (0x605B, 0, 1), (0x605C, 0, 1),           # a shutdown, a disable brake first
        (0x605D, 0, 1),                           # the halt bit brakes on the profile's
        (0x6060, 0, 1),
        (0x6060, 0, 6), (0x6060, 0, 1),       # homing, then back to profile position
    ]
    assert sdo_writes(setup.recorder, 1) == expected
    # Per drive: one NMT reset communication, then (after its configuration) one NMT start.
    nmt = setup.recorder.data(0x000)
    for node in (1, 2):
        mine = [data for data in nmt if data[1] == node]
        assert mine == [bytes([0x82, node]), bytes([0x01, node])]
    assert setup.recorder.data(0x77F)[0] == b'\x05'         # the master's heartbeat
    assert all(drive.state is State.OPERATION_ENABLED for drive in setup.drives)
    # Homed on the current position: q1 reads 0 m (offset 0), q2 its offset 0.035 m.
    assert [feedback.position for feedback in setup.master.feedback()] == [0.0, 0.035]


def test_move_sends_target_counts_with_the_set_point_handshake(rig):
    setup = rig().ready()
    start = len(setup.recorder.data(0x201))
    assert setup.master.move({'q1': 0.0025, 'q2': 0.040}) == (True, '')
    assert setup.until(lambda: [d.position_actual for d in setup.drives] == [2500, 5000]
                       and all(f.statusword & 0x0400 for f in setup.master.feedback()))
    q1_frames = setup.recorder.data(0x201)[start:]
    assert q1_frames[:2] == [struct.pack('<Hi', 0x3F, 2500), struct.pack('<Hi', 0x2F, 2500)]
    assert struct.pack('<Hi', 0x3F, 5000) in setup.recorder.data(0x202)
    positions = [feedback.position for feedback in setup.master.feedback()]
    assert positions == pytest.approx([0.0025, 0.040], abs=1e-12)


@pytest.mark.parametrize('command, reason', [
    ({'q1': 0.0041}, 'q1: position 0.0041 m is outside its limits [-0.004, 0.004] m'),
    ({'q1': float('nan')}, 'q1: position nan is not a finite number'),
    ({'q3': 0.001}, "unknown joint 'q3' (joints: q1, q2)"),
    ({'q2': 0.019}, 'q2: position 0.019 m is outside its limits [0.02, 0.05] m'),
])
def test_bad_commands_are_rejected_not_clamped(rig, command, reason):
    setup = rig().ready()
    before = len(setup.recorder.data(0x201)) + len(setup.recorder.data(0x202))
    # move() checks and sends synchronously: a rejected command has sent nothing on return.
    assert setup.master.move(command) == (False, reason)
    setup.for_bus_time(0.04)
    assert len(setup.recorder.data(0x201)) + len(setup.recorder.data(0x202)) == before


def test_motion_is_refused_until_ready(rig):
    setup = rig()
    accepted, message = setup.master.move({'q1': 0.001})
    assert not accepted and message.startswith('motion refused: starting:')
    setup.ready()


def assert_tripped(setup, reason, timeout=2.0):
    """Both axes quick-stopped, fault reported, motion refused; return the detection delay."""
    start = setup.simulation.now()
    assert setup.until(lambda: setup.master.state is FAULT, timeout), setup.master.reason
    delay = setup.simulation.now() - start
    assert reason in setup.master.fault
    assert any(level == 'error' and reason in text for level, text in setup.events)
    for drive in setup.drives:
        assert setup.until(lambda: drive.state is not State.OPERATION_ENABLED, 1.0)
    accepted, message = setup.master.move({'q1': 0.001})
    assert not accepted and message.endswith('; call recover')
    return delay


def assert_recovers(setup):
    assert setup.master.recover()[0]
    setup.ready()
    assert setup.master.move({'q1': -0.001})[0]
    assert setup.until(lambda: setup.drives[0].position_actual == -1000)


def test_drive_fault_emcy(rig):
    setup = rig().ready()
    setup.inject(1, lambda drive, now: drive.inject_fault(0x2310, now))
    assert assert_tripped(setup, 'q2: drive reported EMCY 0x2310 continuous over-current') < 0.1
    assert setup.drives[0].state is State.QUICK_STOP_ACTIVE
    assert_recovers(setup)


def test_a_fault_that_resets_do_not_clear_ends_the_recover_with_its_cause(rig):
    # A broken encoder: the drive stays in fault through every fault reset, saying nothing.
    from crossstrip_ros.driver.axis import FAULT_RESET_PATIENCE
    setup = rig().ready()
    setup.inject(0, lambda drive, now: drive.inject_fault(0x7305, now, persistent=True))
    assert_tripped(setup, 'q1: drive reported EMCY 0x7305')
    assert setup.master.recover()[0]
    start = setup.simulation.now()
    assert setup.until(lambda: setup.master.state is FAULT, 3.0), setup.master.reason
    # Given up after the patience (plus a cycle and a feedback period), not at a timeout.
    assert FAULT_RESET_PATIENCE < setup.simulation.now() - start < FAULT_RESET_PATIENCE + 0.3
    assert setup.master.fault.startswith('q1: the drive stays in fault after 0.5 s of fault '
                                         'resets: its cause persists (last heard: EMCY 0x7305')
    assert setup.master.reason.endswith('remove the cause; call recover')
    resets = [data for _, can_id, data in list(setup.recorder.frames)
              if can_id == 0x201 and data[0] == 0x80]
    assert resets                                 # the resets did go out on the bus
    setup.inject(0, lambda drive, now: drive.clear_fault_cause(now))
    assert_recovers(setup)


def test_homing_again_on_the_current_position_says_how_far_the_frame_shifts(rig):
    setup = rig().ready()
    assert setup.master.move({'q1': 0.002})[0]
    assert setup.until(lambda: setup.drives[0].position_actual == 2000)
    assert setup.until(lambda: setup.master.feedback()[0].position == 0.002)
    accepted, message = setup.master.home()
    shift = ('q1: homing method 35 makes zero where the slide stands: its joint frame shifts '
             'by +2.000 mm (it reads 0.002000 m now, 0.000000 m after)')
    assert accepted and message == f'homing; {shift}'        # q2 stands at zero: no shift
    assert setup.master.axes[0].warnings[-1] == shift and not setup.master.axes[1].warnings
    setup.ready()
    assert setup.master.feedback()[0].position == 0.0           # the frame did move


HOMING_MODE_WRITE = (0x6060, 0, 6)
# Method 17 finds a switch 50 mm away: at 0.05 m/s homing lasts about a second.
SWITCH_HOMING = {'homing_method': 17, 'homing_speed': 0.05}


def homing_writes(setup):
    return [sdo_writes(setup.recorder, node).count(HOMING_MODE_WRITE) for node in (1, 2)]


def test_a_halt_holds_against_home_until_enable(rig):
    setup = rig().ready()
    assert setup.master.halt()[0]
    before = homing_writes(setup)
    # A home call that comes after the halt (sent before it, perhaps) starts nothing.
    assert setup.master.home() == (False, 'cannot home: halted; call enable or recover')
    setup.for_bus_time(0.1)
    assert homing_writes(setup) == before
    assert all(drive.state is State.QUICK_STOP_ACTIVE for drive in setup.drives)
    assert setup.master.enable(True)[0]
    setup.ready()
    assert setup.master.home()[0]
    setup.ready()
    assert homing_writes(setup) == [count + 1 for count in before]


def test_a_homing_that_a_halt_interrupts_waits_for_home_after_enable(rig):
    setup = rig(axes=slide_axes(q1=SWITCH_HOMING, q2=SWITCH_HOMING))
    assert setup.until(lambda: setup.master.state is DriverState.HOMING)
    assert setup.until(lambda: abs(setup.drives[0].position_actual) > 1000)    # under way
    assert setup.master.halt()[0]
    assert setup.master.enable(True)[0]
    assert setup.until(lambda: setup.master.reason.startswith('not homed'))
    assert setup.master.state is DriverState.HALTED
    interrupted = 'its homing was interrupted by a halt'
    assert setup.master.reason == (f'not homed (q1: {interrupted}; q2: {interrupted}); check '
                                   f'where the slides stand, then call home')
    accepted, message = setup.master.move({'q1': 0.001})
    assert not accepted and message.startswith('motion refused: not homed (q1: its homing')
    assert setup.master.home()[0]
    setup.ready()
    assert [axis.homed for axis in setup.master.axes] == [True, True]
    assert not any(axis.unreferenced for axis in setup.master.axes)


@pytest.mark.parametrize('stop', ['halt', 'enable false'])
def test_a_stop_before_a_due_homing_begins_cancels_it(rig, stop):
    setup = rig().ready()
    before = homing_writes(setup)
    assert setup.master.home()[0]                   # due at the next step: not begun
    assert setup.master.halt()[0] if stop == 'halt' else setup.master.enable(False)[0]
    assert setup.master.enable(True)[0]
    setup.ready()                                   # both homed before: their frame holds
    setup.for_bus_time(0.1)
    assert homing_writes(setup) == before


# (drive, fault switch, reason, detection bound s, command that makes it show)
FAULT_SWITCHES = {
    'heartbeat loss': (0, 'silent_heartbeat', 'q1: heartbeat lost', 0.15 + 0.1, None),
    'stale feedback': (1, 'frozen_feedback', 'q2: feedback stale', 0.1 + 0.1, None),
    'following error': (0, 'stalled', 'EMCY 0x8611 following error', 1.0, {'q1': 0.004}),
}


@pytest.mark.parametrize('kind', sorted(FAULT_SWITCHES))
def test_fault_switches(rig, kind):
    drive, switch, reason, bound, command = FAULT_SWITCHES[kind]
    setup = rig().ready()
    setup.set_fault(drive, switch)
    if command:
        assert setup.master.move(command)[0]
    assert assert_tripped(setup, reason) < bound
    setup.set_fault(drive, switch, False)
    assert_recovers(setup)


def test_a_drive_that_never_boots_is_named(rig):
    def silence(made):
        made.drives[1].faults.refuse_boot = True

    setup = rig(before_start=silence)
    assert_tripped(setup, 'q2: drive node 2 did not answer: no boot-up message', timeout=3.0)
    setup.inject(1, lambda drive, now: (setattr(drive.faults, 'refuse_boot', False),
                                        drive.power_cycle(now)))
    assert_recovers(setup)


def test_when_neither_drive_boots_both_are_named(rig):
    # Both boots time out; whichever fails first trips, the other must not pass silently.
    def silence(made):
        for drive in made.drives:
            drive.faults.refuse_boot = True

    setup = rig(master={'boot_retries': 0}, before_start=silence)
    assert_tripped(setup, 'did not answer: no boot-up message', timeout=3.0)
    first = setup.master.fault
    other = 'q1: drive node 1' if first.startswith('q2') else 'q2: drive node 2'
    assert setup.until(lambda: any(other in text for _, text in setup.events), 3.0)
    [note] = [(level, text) for level, text in setup.events if other in text]
    assert note == ('error', f'{other} did not answer: no boot-up message within '
                             f'{setup.master.config.boot_timeout} s after each of 1 NMT reset '
                             f'communication commands (while in fault: {first})')
    setup.for_bus_time(0.2)                              # and once: the fault still holds
    assert [text for _, text in setup.events if other in text] == [note[1]]


def test_a_stop_while_a_drive_is_awaited_ends_its_boot_at_once(rig):
    # A drive that does not answer keeps its boot waiting boot_timeout after each reset; the
    # stop at the end of the process must not wait with it (the SDO worker ends its job).
    def silence(made):
        made.drives[1].faults.refuse_boot = True

    setup = rig(master={'boot_timeout': 30.0}, before_start=silence)
    assert setup.until(lambda: setup.master.axes[0].operational, 10.0)
    assert setup.master.axes[1].busy                     # q2's boot waits for its boot-up
    started = time.monotonic()
    setup.master.shutdown()
    assert time.monotonic() - started < 5.0              # not 30 s after each of 3 resets


def test_sdo_timeout_during_configuration(rig):
    def deafen(made):
        made.drives[0].faults.deaf_objects.add(0x1017)

    setup = rig(before_start=deafen)
    assert_tripped(setup, 'q1 (node 1): writing 0x1017:00 (Producer heartbeat time) timed out '
                          '(No SDO response received; SDO timeout 0.25 s)')
    setup.inject(0, lambda drive, now: drive.faults.deaf_objects.clear())
    assert_recovers(setup)


def test_a_drive_that_boots_but_answers_no_sdo(rig):
    def drop(made):
        made.drives[0].faults.dropped_sdo_answers = 1000

    setup = rig(before_start=drop)
    assert_tripped(setup, 'q1: drive node 1 sent its boot-up message but does not answer SDO '
                          'requests', timeout=3.0)


def test_one_lost_sdo_answer_after_boot_up_is_retried(rig):
    def drop(made):
        made.drives[1].faults.dropped_sdo_answers = 1

    rig(before_start=drop).ready()


def test_sdo_abort_is_reported_with_its_meaning(rig):
    setup = rig(axes=slide_axes(q2={'homing_method': 1}))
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
            SlideMaster(MasterConfig(axes=slide_axes(eds=str(eds)), **FAST_MASTER), bus=bus)
    finally:
        bus.shutdown()


def test_missing_optional_object_is_skipped_with_one_warning(rig, tmp_path):
    text = open(DEFAULT_EDS).read().replace('[6084]', '[6F84]').replace('=0x6084', '=0x6F84')
    eds = tmp_path / 'no_deceleration.eds'
    eds.write_text(text)
    setup = rig(axes=slide_axes(q1={'eds': str(eds)})).ready()
    warnings = setup.master.axes[0].warnings
    assert warnings == ["q1: the drive's dictionary lacks 0x6084:00; not configured"]
    assert (0x6084, 0, 500000) not in sdo_writes(setup.recorder, 1)
    assert (0x6084, 0, 500000) in sdo_writes(setup.recorder, 2)
    assert setup.master.recover()[0]
    setup.ready()
    assert setup.master.axes[0].warnings == warnings          # still one warning


def test_silent_master_makes_the_drives_fault_within_the_consumer_time(rig):
    setup = rig().ready()
    start = setup.simulation.now()
    setup.master.heartbeat.stop()                              # as if the process died
    assert setup.until(lambda: all(d.state in (State.FAULT, State.FAULT_REACTION_ACTIVE)
                                   for d in setup.drives), 2.0)
    assert setup.simulation.now() - start < 0.3 + 0.1

    def heartbeat_emcys():
        return [data[:2] for node in (1, 2) for data in setup.recorder.data(0x80 + node)
                if data[:2] == struct.pack('<H', 0x8130)]

    assert setup.recorder.wait_for(lambda: len(heartbeat_emcys()) == 2, 1.0), heartbeat_emcys()


def test_a_stopped_heartbeat_trips_the_master_before_the_drives_fault(rig):
    setup = rig().ready()
    setup.master.heartbeat.stop()
    assert setup.until(lambda: setup.master.state is FAULT, 1.0)
    assert 'our heartbeat stopped' in setup.master.fault


def test_shutdown_stops_and_disables_the_drives(rig):
    setup = rig().ready()
    setup.master.move({'q1': 0.004})
    assert setup.until(lambda: setup.drives[0].velocity_actual > 0.0)
    mark = setup.recorder.snapshot()[-1][0]
    setup.master.shutdown()
    frames = [(i, d) for t, i, d in setup.recorder.snapshot(since=mark)]
    q1 = [d[:2] for i, d in frames if i == 0x201]
    # A quick stop first, disable voltage last (a handshake frame may still precede them).
    quick_stop = q1.index(struct.pack('<H', 0x02))
    assert q1[-1] == struct.pack('<H', 0x00) and quick_stop < len(q1) - 1
    assert (0x000, bytes([0x80, 1])) in frames and (0x000, bytes([0x80, 2])) in frames
    assert setup.recorder.wait_for(lambda: all(d.state is State.SWITCH_ON_DISABLED
                                               for d in setup.drives), 1.0)
    # Past the consumer time (the drives' own heartbeats keep the bus time): still not faulted.
    assert setup.recorder.wait_frames(0x701, 20, 2.0)
    assert all(d.state is State.SWITCH_ON_DISABLED for d in setup.drives)
    assert all(d.power_cuts == [] for d in setup.drives)     # disabled at standstill


def test_a_stop_never_seen_at_standstill_disables_at_its_deadline_and_says_so(rig):
    setup = rig().ready()
    assert setup.master.move({'q2': 0.049})[0]
    assert setup.until(lambda: abs(setup.drives[1].velocity_actual) > 0.0)
    setup.set_fault(1, 'frozen_feedback')       # no frame will show q2 at rest
    assert setup.master.enable(False)[0]
    assert setup.until(lambda: any('q2: not at standstill' in message
                                   for _, message in setup.events), 5.0), setup.events
    late = next(m for _, m in setup.events if 'q2: not at standstill' in m)
    assert late.endswith('disabling anyway') and 'after the quick stop' in late
    assert setup.until(lambda: setup.drives[1].state is State.SWITCH_ON_DISABLED, 2.0)
    # The drive itself had braked on its quick stop ramp long before: no cut.
    assert setup.drives[1].power_cuts == []


def test_an_interface_that_does_not_exist_is_one_clear_error():
    with pytest.raises(BusError) as error:
        open_bus('socketcan', 'can_that_is_not_there', 1000000)
    assert str(error.value).startswith("cannot open CAN interface 'socketcan' channel "
                                       "'can_that_is_not_there'")
    assert '\n' not in str(error.value)
    with pytest.raises(BusError):
        open_bus('no_such_interface', 'x', 1000000)


def test_feedback_on_sync(rig):
    setup = rig(master={'feedback_sync': True}).ready()
    assert (0x1800, 2, 1) in sdo_writes(setup.recorder, 1)           # transmission type: SYNC
    assert all((0x1800, 5, 5) not in sdo_writes(setup.recorder, n) for n in (1, 2))
    assert setup.recorder.wait_for(lambda: len(setup.recorder.data(0x080)) > 10, 1.0)
    assert all(data == b'' for data in setup.recorder.data(0x080))
    assert setup.master.move({'q2': 0.021})[0]
    assert setup.until(lambda: setup.master.feedback()[1].position == pytest.approx(0.021))


def test_random_can_traffic_kills_nothing(rig, channel):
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
        # Every error frame counted, every short TPDO (lengths 0 ... 5 per drive) and EMCY
        # (lengths 0 ... 2) set aside.
        assert setup.until(lambda: setup.master.bus_watch.count == 50 and [
            (axis.malformed_frames, axis.malformed_emcys) for axis in setup.master.axes] == [
            (6, 3), (6, 3)], 3.0)
        assert setup.master.state is READY, setup.master.reason
        assert setup.master.move({'q1': -0.0035, 'q2': 0.049})[0]
        assert setup.until(lambda: setup.drives[0].position_actual == -3500)
    finally:
        noise.shutdown()
    # Whatever arrived, every target the drives received was within the joint limits.
    for node, (low, high) in ((1, (-4000, 4000)), (2, (-15000, 15000))):
        targets = [struct.unpack('<Hi', d)[1] for d in setup.recorder.data(0x200 + node)
                   if len(d) == 6]
        assert targets and all(low <= t <= high for t in targets)


class _RefusingNetwork:
    """A network whose sends fail (an interface that refuses frames: a full TX queue)."""

    def send_message(self, can_id, data):
        raise can.CanOperationError('Transmit buffer full')


def test_heartbeat_send_errors_trip_the_master_and_are_kept(rig):
    setup = rig().ready()
    heartbeat = setup.master.heartbeat
    heartbeat.network = _RefusingNetwork()           # only our heartbeat's sends fail
    assert setup.until(lambda: setup.master.state is FAULT, 2.0)
    assert setup.master.fault.startswith('our heartbeat has not gone out for ')
    assert 'CanOperationError: Transmit buffer full' in setup.master.fault
    assert heartbeat.running and heartbeat.errors > 0          # still trying


def test_a_reversed_axis_boots_and_moves_the_right_way(rig):
    # counts_per_meter < 0: the drive counts down as the joint goes up (a slide mounted the
    # other way round). Before: configure failed, "profile_velocity 0.02 exceeds the drive's
    # 0x607F max profile velocity (-0.2 in SI units)".
    axes = slide_axes(q2={'counts_per_meter': -1e6})
    setup = rig(axes=axes).ready()
    assert setup.master.state is READY, setup.master.reason
    writes = {(index, sub): value for index, sub, value in sdo_writes(setup.recorder, 2)}
    assert writes[(0x6081, 0)] == 20000                          # speeds keep their sign
    assert (writes[(0x607D, 1)], writes[(0x607D, 2)]) == ((-15000) & 0xFFFFFFFF, 15000)
    assert setup.master.move({'q2': 0.040})[0]
    assert setup.until(lambda: setup.drives[1].position_actual == -5000)
    assert setup.until(lambda: setup.master.feedback()[1].position == pytest.approx(0.040))
    assert setup.master.state is READY


def test_a_malformed_emcy_is_reported_as_an_error_and_counted(rig, channel):
    setup = rig().ready()
    noise = can.Bus(interface='virtual', channel=channel)
    try:
        noise.send(can.Message(arbitration_id=0x81, data=b'\x30\x81\x11',
                               is_extended_id=False))
        assert setup.until(lambda: setup.master.axes[0].malformed_emcys == 1, 3.0)
        assert setup.until(lambda: any(level == 'error' and 'EMCY' in text
                                       for level, text in setup.events), 3.0)
    finally:
        noise.shutdown()
    # Before: canopen's consumer logged the parse error, which our bridge demoted to DEBUG.
    assert ('error', 'q1: drive node 1 sent an EMCY frame of 3 bytes (30 81 11; CiA 301 EMCY '
                     'has 8): what it said is unknown') in setup.events
    assert setup.master.state is READY        # counted and said; the statusword tells faults


def test_a_stop_drops_the_sdo_work_still_queued_for_its_axis(rig):
    import dataclasses

    from crossstrip_ros.cia402 import objects as od

    setup = rig().ready()
    q2 = setup.master.axes[1]
    setup.set_fault(1, 'sdo_delay', 0.2)
    reads = [q2.read_object(0x1000) for _ in range(3)]          # the worker is busy 0.6 s
    faster = [dataclasses.replace(axis.config, velocity=0.015) for axis in setup.master.axes]
    writes = setup.master.set_profile(faster)
    assert setup.master.halt()[0]                               # before q2's write began
    assert setup.until(lambda: all(w.done.done() for w in writes), 5.0)
    assert str(writes[1].done.exception()) == ('q2: a stop came first; the profile write was '
                                               'dropped')
    assert any(read.cancelled() for read in reads)
    setup.for_bus_time(0.7)
    assert (od.PROFILE_VELOCITY, 0, 15000) not in sdo_writes(setup.recorder, 2)
    assert q2.config.velocity == 0.02
