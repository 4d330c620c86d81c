"""The simulated drive, frame by frame and instant by instant (no bus, no threads)."""

import struct

from crossstrip_ros.cia402.statemachine import State
from crossstrip_ros.slide_sim.drive import SimulatedDrive
from crossstrip_ros.slide_sim.motion import trapezoid_time
import pytest

NODE = 3


class Bench:
    """A drive with a clock and frame helpers."""

    def __init__(self, **kwargs):
        self.now = 0.0
        self.drive = SimulatedDrive(NODE, now=0.0, **kwargs)

    def run(self, seconds, dt=0.001):
        frames = []
        end = self.now + seconds
        while self.now < end - 1e-12:
            self.now += dt
            frames += self.drive.tick(self.now)
        return frames

    def send(self, can_id, data):
        return self.drive.receive(can_id, data, self.now)

    def sdo_write(self, index, subindex, value, size):
        command = 0x23 | (4 - size) << 2
        payload = (value & 0xFFFFFFFF).to_bytes(4, 'little')
        return self.send(0x600 + NODE, struct.pack('<BHB', command, index, subindex) + payload)

    def sdo_read(self, index, subindex=0):
        return self.send(0x600 + NODE, struct.pack('<BHB4x', 0x40, index, subindex))

    def operational(self):
        self.run(0.002)
        self.send(0x000, bytes([0x01, NODE]))
        return self

    def controlword(self, controlword, target=0):
        return self.send(0x200 + NODE, struct.pack('<Hi', controlword, target))

    def enabled(self):
        self.operational()
        self.sdo_write(0x6060, 0, 1, 1)
        for controlword in (0x06, 0x07, 0x0F):
            self.controlword(controlword)
        assert self.drive.state is State.OPERATION_ENABLED
        return self


def test_boot_up_message_then_pre_operational():
    bench = Bench()
    frames = bench.run(0.002)
    assert (0x700 + NODE, b'\x00') in frames
    assert bench.drive.nmt_state == 0x7F
    assert bench.drive.state is State.SWITCH_ON_DISABLED


def test_boot_delay_and_refused_boot():
    bench = Bench()
    bench.drive.faults.boot_delay = 0.5
    assert bench.run(0.4) == []
    assert (0x700 + NODE, b'\x00') in bench.run(0.2)
    silent = Bench()
    silent.drive.faults.refuse_boot = True
    assert silent.run(1.0) == []
    assert silent.sdo_read(0x1000) == []


def test_expedited_sdo_write_read_and_aborts():
    bench = Bench()
    bench.run(0.002)
    # Write 0x1017 = 100 ms (2 bytes): answer 0x60; read back: 0x4B (2 bytes) 64 00.
    answer = bench.sdo_write(0x1017, 0, 100, 2)
    assert answer == [(0x580 + NODE, bytes.fromhex('6017100000000000'))]
    assert bench.sdo_read(0x1017) == [(0x580 + NODE, bytes.fromhex('4b17100064000000'))]
    assert bench.sdo_read(0x1000) == [(0x580 + NODE, bytes.fromhex('4300100092010200'))]
    abort = struct.Struct('<BHBI')

    def abort_code(frames):
        command, _, _, code = abort.unpack(frames[0][1])
        assert command == 0x80
        return code

    assert abort_code(bench.sdo_read(0x2000)) == 0x06020000          # no object
    assert abort_code(bench.sdo_read(0x1018, 9)) == 0x06090011       # no subindex
    assert abort_code(bench.sdo_write(0x6041, 0, 1, 2)) == 0x06010002  # read only
    assert abort_code(bench.sdo_write(0x1017, 0, 1, 4)) == 0x06070010  # wrong length
    assert abort_code(bench.sdo_write(0x6060, 0, 3, 1)) == 0x06090030  # unsupported mode
    assert abort_code(bench.sdo_write(0x6098, 0, 1, 1)) == 0x06090030  # unsupported homing


def test_dropped_sdo_answers():
    bench = Bench()
    bench.run(0.002)
    bench.drive.faults.dropped_sdo_answers = 1
    assert bench.sdo_read(0x1017) == []
    assert len(bench.sdo_read(0x1017)) == 1


def test_heartbeat_producer_period():
    bench = Bench()
    bench.run(0.002)
    bench.sdo_write(0x1017, 0, 50, 2)
    beats = [f for f in bench.run(1.0) if f[0] == 0x700 + NODE]
    assert len(beats) in (19, 20, 21) and beats[0][1] == b'\x7f'
    bench.drive.faults.silent_heartbeat = True
    assert not [f for f in bench.run(0.5) if f[0] == 0x700 + NODE]


def test_power_state_machine_and_statusword():
    bench = Bench().operational()
    bench.sdo_write(0x605A, 0, 6, 2)       # a holding quick stop: enable operation leaves it
    sequence = [(0x06, State.READY_TO_SWITCH_ON, 0x0231), (0x07, State.SWITCHED_ON, 0x0233),
                (0x0F, State.OPERATION_ENABLED, 0x0637), (0x02, State.QUICK_STOP_ACTIVE, None),
                (0x0F, State.OPERATION_ENABLED, None), (0x00, State.SWITCH_ON_DISABLED, 0x0240)]
    bench.sdo_write(0x6060, 0, 1, 1)
    for controlword, state, statusword in sequence:
        bench.controlword(controlword)
        assert bench.drive.state is state
        if statusword is not None:
            assert bench.drive.value(0x6041) == statusword


def test_quick_stop_is_left_by_enable_operation_only_where_it_holds():
    bench = Bench().enabled()
    assert bench.drive.value(0x605A) == 2                # the shipped EDS: CiA 402's default
    bench.controlword(0x02)
    assert bench.drive.state is State.QUICK_STOP_ACTIVE
    bench.controlword(0x0F)                              # transition 16 needs codes 5 ... 8
    assert bench.drive.state is State.QUICK_STOP_ACTIVE
    bench.run(0.002)
    assert bench.drive.state is State.SWITCH_ON_DISABLED   # at rest, code 2 ends there


def test_tpdo_on_event_timer_and_on_change():
    bench = Bench().operational()
    bench.run(0.001)
    bench.send(0x000, bytes([0x80, NODE]))              # pre-operational to configure
    bench.sdo_write(0x1800, 5, 10, 2)                   # event timer 10 ms
    bench.send(0x000, bytes([0x01, NODE]))
    tpdos = [f for f in bench.run(0.1) if f[0] == 0x180 + NODE]
    assert 9 <= len(tpdos) <= 11
    statusword, position = struct.unpack('<Hi', tpdos[-1][1])
    assert statusword == 0x0240 and position == 0
    changed = bench.controlword(0x06) + bench.run(0.001)
    assert [f for f in changed if f[0] == 0x180 + NODE][0][1][:2] == struct.pack('<H', 0x0231)


def test_profile_position_move_takes_the_trapezoid_time():
    bench = Bench().enabled()
    bench.sdo_write(0x6081, 0, 10000, 4)     # 10 000 counts/s
    bench.sdo_write(0x6083, 0, 50000, 4)     # 50 000 counts/s^2
    bench.sdo_write(0x6084, 0, 50000, 4)
    bench.controlword(0x3F, 20000)
    assert bench.drive.value(0x6041) & 0x1000           # set-point acknowledged
    bench.controlword(0x2F, 20000)
    assert not bench.drive.value(0x6041) & 0x1000
    ideal = trapezoid_time(20000, 10000, 50000, 50000)  # 0.2 s ramps + 1.8 s cruise = 2.2 s
    assert ideal == pytest.approx(2.2)
    bench.run(ideal - 0.02)
    assert not bench.drive.value(0x6041) & 0x0400
    bench.run(0.04)
    assert bench.drive.value(0x6041) & 0x0400           # target reached
    assert bench.drive.position_actual == 20000


def test_targets_are_held_within_the_software_limits():
    bench = Bench().enabled()
    bench.sdo_write(0x607D, 2, 5000, 4)
    bench.controlword(0x3F, 9000)
    assert bench.drive.value(0x6041) & 0x0800           # internal limit active
    bench.controlword(0x2F, 9000)
    bench.run(3.0)
    assert bench.drive.position_actual == 5000


def test_homing_on_the_current_position():
    bench = Bench(position=12345).enabled()
    bench.sdo_write(0x607C, 0, -100, 4)
    bench.sdo_write(0x6060, 0, 6, 1)
    bench.controlword(0x1F)
    bench.run(0.002)
    assert bench.drive.value(0x6041) & 0x1400 == 0x1400   # homing attained, target reached
    assert bench.drive.position_actual == -100


def test_homing_on_the_negative_limit_switch():
    bench = Bench(position=1000, negative_limit_switch=-2000).enabled()
    bench.sdo_write(0x6098, 0, 17, 1)
    bench.sdo_write(0x6099, 1, 10000, 4)
    bench.sdo_write(0x6060, 0, 6, 1)
    bench.controlword(0x1F)
    bench.run(0.1)
    assert not bench.drive.value(0x6041) & 0x1000
    bench.run(0.5)
    assert bench.drive.value(0x6041) & 0x1000
    assert bench.drive.slide_position == pytest.approx(-2000, abs=1)
    assert bench.drive.position_actual == 0


def test_injected_fault_sends_emcy_and_reset_clears_it():
    bench = Bench().enabled()
    frames = bench.drive.tick(bench.now)
    bench.drive.inject_fault(0x4310, bench.now)
    frames = bench.run(0.01)
    assert (0x80 + NODE, struct.pack('<HB5x', 0x4310, 0x09)) in frames
    assert bench.drive.state is State.FAULT
    assert bench.drive.value(0x603F) == 0x4310
    bench.controlword(0x80)
    assert bench.drive.state is State.SWITCH_ON_DISABLED
    assert bench.drive.value(0x1001) == 0


def test_a_persistent_fault_outlives_fault_resets_until_its_cause_is_cleared():
    bench = Bench().enabled()
    bench.drive.inject_fault(0x7305, bench.now, persistent=True)    # incremental encoder 1
    frames = bench.run(0.01)
    emcy = (0x80 + NODE, struct.pack('<HB5x', 0x7305, 0x01))    # generic error only
    assert emcy in frames and bench.drive.state is State.FAULT
    for _ in range(3):                      # each reset: nothing changes, nothing is said
        bench.controlword(0x00)
        answer = bench.controlword(0x80)
        assert bench.drive.state is State.FAULT
        assert not [frame for frame in answer + bench.run(0.01) if frame[0] == 0x80 + NODE]
        assert bench.drive.value(0x603F) == 0x7305
        assert bench.drive.value(0x6041) & 0x0008          # statusword: fault
    bench.drive.clear_fault_cause(bench.now)
    bench.controlword(0x00)
    bench.controlword(0x80)
    assert bench.drive.state is State.SWITCH_ON_DISABLED
    assert bench.drive.value(0x603F) == 0


def test_stall_trips_the_following_error():
    bench = Bench().enabled()
    bench.drive.faults.stalled = True
    bench.controlword(0x3F, 50000)
    frames = bench.run(1.0)
    assert (0x80 + NODE, struct.pack('<HB5x', 0x8611, 0x21)) in frames
    assert bench.drive.state is State.FAULT
    assert bench.drive.position_actual == 0


HEARTBEAT_EMCY = (0x80 + NODE, struct.pack('<HB5x', 0x8130, 0x11))


def silenced_master(abort_connection):
    """Return an enabled drive that last heard its master (100 ms consumer) 90 ms ago."""
    bench = Bench().enabled()
    bench.sdo_write(0x605A, 0, 6, 2)                    # a quick stop holds (as configured)
    bench.sdo_write(0x6007, 0, abort_connection, 2)
    bench.sdo_write(0x1016, 1, 0x7F << 16 | 100, 4)     # master 127, 100 ms
    bench.send(0x77F, b'\x05')
    frames = bench.run(0.09)
    assert HEARTBEAT_EMCY not in frames and bench.drive.state is State.OPERATION_ENABLED
    return bench


def test_master_silence_faults_the_drive_within_the_consumer_time():
    bench = silenced_master(abort_connection=1)            # what the master writes
    frames = bench.run(0.03)
    assert HEARTBEAT_EMCY in frames
    assert bench.drive.state in (State.FAULT_REACTION_ACTIVE, State.FAULT)


@pytest.mark.parametrize('option, state', [(0, State.OPERATION_ENABLED),
                                           (2, State.SWITCH_ON_DISABLED),
                                           (3, State.QUICK_STOP_ACTIVE)])
def test_master_silence_does_what_the_abort_connection_option_code_says(option, state):
    bench = silenced_master(option)
    frames = bench.run(0.03)
    assert HEARTBEAT_EMCY in frames                        # said in every case
    assert bench.drive.state is state


def test_rpdo_only_when_operational_and_of_the_mapped_length():
    bench = Bench()
    bench.run(0.002)
    bench.controlword(0x06)
    assert bench.drive.state is State.SWITCH_ON_DISABLED       # pre-operational: ignored
    bench.send(0x000, bytes([0x01, 0]))                          # start all nodes
    short = bench.send(0x200 + NODE, b'\x06')
    assert short == [(0x80 + NODE, struct.pack('<HB5x', 0x8210, 0x10))]
    bench.controlword(0x06)
    assert bench.drive.state is State.READY_TO_SWITCH_ON


# -- motion dynamics: every stop mid-motion, against the ramps' own figures ------------------

CRUISE = 10000                 # counts/s
PROFILE_RAMP = 50000           # counts/s^2, 0x6083 and 0x6084
QUICK_STOP_RAMP = 100000       # counts/s^2, 0x6085
COAST = 20000                  # counts/s^2, the slide's friction with the power stage off


def cruising(option_code=2, **kwargs):
    """Return a drive at cruise speed toward a far target (0.5 s in: at 4000 counts)."""
    bench = Bench(coast_deceleration=kwargs.pop('coast', COAST), **kwargs).enabled()
    bench.sdo_write(0x6081, 0, CRUISE, 4)
    bench.sdo_write(0x6083, 0, PROFILE_RAMP, 4)
    bench.sdo_write(0x6084, 0, PROFILE_RAMP, 4)
    bench.sdo_write(0x6085, 0, QUICK_STOP_RAMP, 4)
    bench.sdo_write(0x605A, 0, option_code, 2)
    bench.controlword(0x3F, 100000)
    bench.controlword(0x2F, 100000)
    bench.run(0.5)
    # 0.2 s of ramp (1000 counts), then 0.3 s at cruise.
    assert bench.drive.velocity_actual == CRUISE
    assert bench.drive.position_actual == pytest.approx(4000, abs=10)
    assert bench.drive.value(0x606C) == CRUISE
    return bench


def braking_distance(ramp, speed=CRUISE):
    return speed * speed / (2.0 * ramp)


@pytest.mark.parametrize('code, ramp, end', [
    (1, PROFILE_RAMP, State.SWITCH_ON_DISABLED), (2, QUICK_STOP_RAMP, State.SWITCH_ON_DISABLED),
    (3, QUICK_STOP_RAMP, State.SWITCH_ON_DISABLED), (5, PROFILE_RAMP, State.QUICK_STOP_ACTIVE),
    (6, QUICK_STOP_RAMP, State.QUICK_STOP_ACTIVE), (7, QUICK_STOP_RAMP, State.QUICK_STOP_ACTIVE)])
def test_quick_stop_brakes_on_the_ramp_of_its_option_code(code, ramp, end):
    bench = cruising(code)
    start = bench.drive.position_actual
    bench.controlword(0x02)
    assert bench.drive.state is State.QUICK_STOP_ACTIVE
    bench.run(0.002)
    assert not bench.drive.value(0x6041) & 0x0400       # still braking: no standstill yet
    bench.run(CRUISE / ramp + 0.01)
    # v^2 / 2a: 500 counts on the quick stop ramp, 1000 on the profile's.
    assert bench.drive.position_actual - start == pytest.approx(braking_distance(ramp), abs=15)
    assert bench.drive.velocity_actual == 0.0 and bench.drive.value(0x606C) == 0
    assert bench.drive.state is end
    assert bench.drive.power_cuts == []                 # braked under power, to rest
    if end is State.QUICK_STOP_ACTIVE:
        assert bench.drive.value(0x6041) & 0x0400       # standstill in quick stop
        held = bench.drive.position_actual
        bench.run(0.5)
        assert bench.drive.position_actual == held


def test_quick_stop_option_code_0_cuts_the_power_stage_and_the_slide_coasts(caplog):
    bench = cruising(0)
    start = bench.drive.position_actual
    bench.controlword(0x02)
    assert bench.drive.state is State.SWITCH_ON_DISABLED
    bench.run(CRUISE / COAST + 0.01)
    assert bench.drive.position_actual - start == pytest.approx(braking_distance(COAST), abs=15)
    assert [(speed, after) for speed, _, after in bench.drive.power_cuts] == [
        (pytest.approx(CRUISE), State.SWITCH_ON_DISABLED)]
    assert 'power stage cut while moving at 10000 counts/s' in caplog.text


@pytest.mark.parametrize('controlword', [0x00, 0x06, 0x07])
def test_a_power_stage_switched_off_under_a_moving_slide_lets_it_coast(controlword):
    bench = cruising(6)
    start = bench.drive.position_actual
    bench.controlword(controlword)     # disable voltage, shutdown, disable operation
    assert len(bench.drive.power_cuts) == 1
    bench.run(CRUISE / COAST + 0.01)
    assert bench.drive.position_actual - start == pytest.approx(braking_distance(COAST), abs=15)


def test_ideal_motion_stops_at_once_when_the_power_stage_is_cut():
    bench = cruising(6, coast=float('inf'))
    start = bench.drive.position_actual
    bench.controlword(0x00)
    bench.run(0.1)
    assert bench.drive.position_actual == start and len(bench.drive.power_cuts) == 1


def test_halt_brakes_on_the_profile_deceleration_and_holds():
    bench = cruising()
    start = bench.drive.position_actual
    bench.controlword(0x12F, 100000)
    bench.run(CRUISE / PROFILE_RAMP + 0.01)
    assert bench.drive.position_actual - start == pytest.approx(
        braking_distance(PROFILE_RAMP), abs=15)
    assert bench.drive.state is State.OPERATION_ENABLED
    assert bench.drive.value(0x6041) & 0x0400           # halted at rest: target reached
    assert bench.drive.power_cuts == []


def test_a_fault_mid_motion_brakes_on_the_quick_stop_ramp_before_the_fault_state():
    bench = cruising()
    bench.sdo_write(0x605E, 0, 2, 2)                    # the fault reaction the master writes
    start = bench.drive.position_actual
    bench.drive.inject_fault(0x2310, bench.now)
    assert bench.drive.state is State.FAULT_REACTION_ACTIVE
    bench.run(CRUISE / QUICK_STOP_RAMP + 0.01)
    assert bench.drive.state is State.FAULT
    assert bench.drive.position_actual - start == pytest.approx(
        braking_distance(QUICK_STOP_RAMP), abs=15)
    assert bench.drive.power_cuts == []


def test_a_fault_reaction_of_1_brakes_on_the_profile_deceleration():
    bench = cruising()
    bench.sdo_write(0x605E, 0, 1, 2)
    start = bench.drive.position_actual
    bench.drive.inject_fault(0x2310, bench.now)
    bench.run(CRUISE / PROFILE_RAMP + 0.01)
    assert bench.drive.state is State.FAULT and bench.drive.power_cuts == []
    assert bench.drive.position_actual - start == pytest.approx(
        braking_distance(PROFILE_RAMP), abs=15)


def test_the_vendor_default_fault_reaction_0_cuts_the_power_stage_and_the_slide_coasts():
    bench = cruising()
    assert bench.drive.value(0x605E) == 0               # the shipped dictionary's default
    start = bench.drive.position_actual
    bench.drive.inject_fault(0x2310, bench.now)
    assert bench.drive.state is State.FAULT
    bench.run(CRUISE / COAST + 0.01)
    assert bench.drive.position_actual - start == pytest.approx(braking_distance(COAST), abs=15)
    assert [(speed, before, after) for speed, before, after in bench.drive.power_cuts] == [
        (pytest.approx(CRUISE), State.OPERATION_ENABLED, State.FAULT)]


@pytest.mark.parametrize('controlword, index, end', [(0x06, 0x605B, State.READY_TO_SWITCH_ON),
                                                     (0x07, 0x605C, State.SWITCHED_ON)])
def test_shutdown_and_disable_operation_with_option_code_1_brake_first(
        controlword, index, end):
    bench = cruising(6)
    bench.sdo_write(index, 0, 1, 2)
    start = bench.drive.position_actual
    bench.controlword(controlword)
    assert bench.drive.state is State.OPERATION_ENABLED      # braking, under power
    bench.run(CRUISE / PROFILE_RAMP + 0.01)
    assert bench.drive.state is end and bench.drive.power_cuts == []
    assert bench.drive.position_actual - start == pytest.approx(
        braking_distance(PROFILE_RAMP), abs=15)


def test_a_busy_drive_answers_sdo_late_but_answers():
    bench = Bench()
    bench.run(0.002)
    bench.drive.faults.sdo_delay = 0.05
    assert bench.sdo_read(0x1017) == []                 # taken, not yet answered
    assert [f for f in bench.run(0.04) if f[0] == 0x580 + NODE] == []
    frames = bench.run(0.02)
    assert [data[0] for can_id, data in frames if can_id == 0x580 + NODE] == [0x4B]
