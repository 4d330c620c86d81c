"""The driver node in-process with real rclpy, against simulated drives on a virtual channel."""

import subprocess
import sys

from crossstrip_ros.cia402.statemachine import State
from crossstrip_ros.driver.state import DriverState
from crossstrip_testing import call, set_points, values
from crossstrip_testing.processes import environment
from diagnostic_msgs.msg import DiagnosticStatus
import numpy as np
import pytest
from std_srvs.srv import SetBool, Trigger
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint


@pytest.fixture
def node_rig(rig):
    def make(**parameters):
        return rig('driver', parameters=parameters)
    return make


def bus_status(rig):
    return rig.client.bus_status()


def rejections(rig):
    return int(bus_status(rig).get('rejected_commands', 0))


def test_joint_states_at_the_state_rate(node_rig):
    rig = node_rig(state_rate=200.0).ready()
    states = rig.client.joint_states
    assert rig.until(lambda: len(states) > 10)
    start = len(states)
    # One second by the bus's clock (the drives' heartbeats), then the rate by the stamps.
    rig.for_bus_time(1.0)
    stamps = [s.header.stamp.sec + s.header.stamp.nanosec * 1e-9 for s in list(states)[start:]]
    rate = (len(stamps) - 1) / (stamps[-1] - stamps[0])
    # Above what the default (100 Hz) can give, and not above 200 Hz: 150-210 Hz on an idle
    # machine, 119 Hz measured beside two busy processes (a late cycle is not made up).
    assert 110.0 < rate < 230.0, rate
    last = states[-1]
    assert list(last.name) == ['q1', 'q2']
    assert list(last.position) == pytest.approx([0.0, 0.035])     # homed at q2's offset
    assert list(last.velocity) == [0.0, 0.0]


def test_joint_command_moves_the_slides(node_rig):
    rig = node_rig().ready()
    rig.client.send_joints(['q2', 'q1'], [0.04, -0.002])
    states = rig.client.joint_states
    assert rig.until(lambda: states and list(states[-1].position) == pytest.approx(
        [-0.002, 0.04], abs=1e-9))
    assert set_points(rig.recorder, 1) == [-2000]
    assert set_points(rig.recorder, 2) == [5000]            # (0.04 - 0.035) * 1e6


@pytest.mark.parametrize('names, positions, reason', [
    (['q1'], [float('nan')], "non-finite position for ['q1']"),
    (['q1'], [0.0041], 'q1: position 0.0041 m is outside its limits [-0.004, 0.004] m'),
    (['q2'], [0.0199], 'q2: position 0.0199 m is outside its limits [0.02, 0.05] m'),
    (['q3'], [0.001], "unknown joint(s) ['q3']"),
    (['q1', 'q2'], [0.001], '2 names but 1 positions'),
    (['q1', 'q1'], [0.001, 0.002], "joint names repeat: ['q1', 'q1']"),
    ([], [], 'no joint names'),
])
def test_bad_joint_commands_never_reach_the_bus(node_rig, names, positions, reason):
    rig = node_rig().ready()
    assert rig.until(lambda: bus_status(rig))
    before = rejections(rig)
    rig.client.send_joints(names, positions)
    # The rejection shows on diagnostics, with its reason: then nothing was sent.
    assert rig.until(lambda: rejections(rig) == before + 1)
    assert reason in bus_status(rig)['last_rejection']
    assert set_points(rig.recorder, 1) == [] and set_points(rig.recorder, 2) == []
    assert rig.master.state is DriverState.READY


def trajectory(names, *points, stamp=None):
    """Return a JointTrajectory of (seconds, positions) points."""
    message = JointTrajectory(joint_names=names)
    if stamp is not None:
        message.header.stamp = stamp
    for seconds, positions in points:
        point = JointTrajectoryPoint(positions=positions)
        point.time_from_start.sec = int(seconds)
        point.time_from_start.nanosec = round((seconds - int(seconds)) * 1e9)
        message.points.append(point)
    return message


def position_at(states, t, index):
    """Return joint ``index``'s position at ROS time t, interpolated between joint_states."""
    times = [s.header.stamp.sec + s.header.stamp.nanosec * 1e-9 for s in states]
    positions = [s.position[index] for s in states]
    return float(np.interp(t, times, positions))


def test_joint_trajectory_reaches_each_point_at_its_time(node_rig):
    rig = node_rig().ready()
    states = rig.client.joint_states
    points = [(0.5, [0.001, 0.032]), (1.0, [0.002, 0.034]), (1.6, [-0.001, 0.034])]
    now = rig.client.node.get_clock().now()
    start = now.nanoseconds * 1e-9
    rig.client.joint_trajectory.publish(trajectory(['q1', 'q2'], *points, stamp=now.to_msg()))
    assert rig.until(lambda: states and states[-1].header.stamp.sec + states[-1].header.stamp
                     .nanosec * 1e-9 > start + 2.5, timeout=10.0)
    record = list(states)
    errors = [(position_at(record, start + seconds, i) - value)
              for seconds, positions in points for i, value in enumerate(positions)]
    # Led by the control delay and the braking distance, the drives are within 0.1-0.25 mm of
    # each point at its time on an idle machine (the corners, where a profile-position drive
    # cannot turn at once); beside two busy processes a late cycle adds to it (0.3-0.7 mm).
    # Sent at their times, as before, each point would only start its move then: 1-3 mm off
    # here, the length of its segment -- which this bound still tells apart.
    print("position errors at the points' times (mm):", [round(e * 1e3, 3) for e in errors])
    assert max(map(abs, errors)) < 9e-4, errors
    assert list(record[-1].position) == pytest.approx([-0.001, 0.034], abs=1e-9)
    # Streamed, a set-point per cycle (fewer on a busy machine), none beyond the points (so the
    # limits hold between them), the last one the last point.
    q1 = set_points(rig.recorder, 1)
    assert len(q1) > 20 and q1[-1] == -1000 and max(q1) <= 2000 and min(q1) == -1000


def _seconds(msg):
    return msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9


def test_a_trajectory_that_ended_in_the_past_is_refused_and_nothing_moves(node_rig):
    from rclpy.duration import Duration

    rig = node_rig().ready()
    assert rig.until(lambda: bus_status(rig))
    before = rejections(rig)
    stamp = rig.client.node.get_clock().now() - Duration(seconds=5.0)
    rig.client.joint_trajectory.publish(trajectory(['q2'], (1.0, [0.040]),
                                                   stamp=stamp.to_msg()))
    assert rig.until(lambda: rejections(rig) == before + 1)
    assert bus_status(rig)['last_rejection'].startswith(
        'joint_trajectory rejected: it ended 4.'), bus_status(rig)['last_rejection']
    rig.for_bus_time(0.3)
    # Before: played from 5 s ago, its one sample was its end, and q2 went 5 mm at once.
    assert set_points(rig.recorder, 2) == [] and rig.drives[1].slide_position == 0


def test_a_trajectory_stamped_in_the_future_waits_for_its_time(node_rig):
    from rclpy.duration import Duration

    rig = node_rig().ready()
    states = rig.client.joint_states
    begins = rig.client.node.get_clock().now() + Duration(seconds=1.0)
    rig.client.joint_trajectory.publish(trajectory(['q2'], (0.5, [0.040]),
                                                   stamp=begins.to_msg()))
    t0 = begins.nanoseconds * 1e-9
    assert rig.until(lambda: states and _seconds(states[-1]) > t0 + 1.0, timeout=10.0)
    record = list(states)
    waiting = [s.position[1] for s in record if _seconds(s) < t0 - 0.05]
    assert waiting and max(abs(p - 0.035) for p in waiting) < 2e-6     # held until its time
    assert record[-1].position[1] == pytest.approx(0.040, abs=1e-9)


def test_a_trajectory_stamped_a_while_ago_starts_from_its_beginning_without_a_jump(node_rig):
    from rclpy.duration import Duration

    rig = node_rig().ready()
    states = rig.client.joint_states
    began = rig.client.node.get_clock().now() - Duration(seconds=0.4)
    # 5 mm in 1 s; by its stamp 40 % of it is due at once: 2 mm in one set-point.
    rig.client.joint_trajectory.publish(trajectory(['q2'], (1.0, [0.040]),
                                                   stamp=began.to_msg()))
    assert rig.until(lambda: states and states[-1].position[1] == pytest.approx(0.040, abs=1e-9)
                     and states[-1].velocity[1] == 0.0, timeout=10.0)
    sent = set_points(rig.recorder, 2)
    # The first set-point one control cycle (or two) into the path: 50-100 um, never 2 mm.
    assert 0 < sent[0] <= 300 and sent[-1] == 5000, sent[:5]


def test_empty_joint_trajectory_stops_the_one_playing(node_rig):
    rig = node_rig().ready()
    states = rig.client.joint_states
    rig.client.joint_trajectory.publish(trajectory(['q1'], (2.0, [0.004])))
    assert rig.until(lambda: states and states[-1].position[0] > 0.001, timeout=5.0)
    rig.client.joint_trajectory.publish(JointTrajectory())
    assert rig.until(lambda: states[-1].velocity[0] == 0.0 and states[-2].velocity[0] == 0.0,
                     timeout=5.0)
    held = states[-1].position[0]
    rig.for_bus_time(2.5)                                    # past the trajectory's end
    assert states[-1].position[0] == pytest.approx(held, abs=2e-6)
    assert 0.001 < held < 0.0035                             # stopped short of 0.004 m
    assert rig.master.state is DriverState.READY


def test_trajectory_faster_than_the_profile_is_rejected(node_rig):
    rig = node_rig().ready()
    assert rig.until(lambda: bus_status(rig))
    before = rejections(rig)
    # The test rig's profile velocity is 0.02 m/s; the second segment needs 0.03 m/s.
    rig.client.joint_trajectory.publish(trajectory(['q1'], (0.1, [0.001]), (0.2, [0.004])))
    assert rig.until(lambda: rejections(rig) == before + 1)
    assert bus_status(rig)['last_rejection'] == (
        'joint_trajectory rejected: point 1: q1 would have to move at 0.03 m/s, faster than '
        'its profile_velocity 0.02 m/s')
    assert set_points(rig.recorder, 1) == []


def test_trajectory_with_a_bad_point_is_rejected_whole(node_rig):
    rig = node_rig().ready()
    points = [JointTrajectoryPoint(positions=[0.001]), JointTrajectoryPoint(positions=[0.009])]
    points[1].time_from_start.sec = 1
    assert rig.until(lambda: bus_status(rig))
    before = rejections(rig)
    rig.client.joint_trajectory.publish(JointTrajectory(joint_names=['q1'], points=points))
    assert rig.until(lambda: rejections(rig) == before + 1)
    assert 'joint_trajectory rejected: q1: position 0.009 m is outside its limits' in \
        bus_status(rig)['last_rejection']
    assert set_points(rig.recorder, 1) == []


def test_halt_enable_and_recover_services(node_rig):
    rig = node_rig().ready()
    assert call(rig, Trigger, 'crossstrip_driver/halt', Trigger.Request()).success
    assert rig.until(lambda: all(d.state is State.QUICK_STOP_ACTIVE for d in rig.drives))
    before = rejections(rig)
    rig.client.send_joints(['q1'], [0.001])
    assert rig.until(lambda: rejections(rig) == before + 1)
    assert 'motion refused: halted' in bus_status(rig)['last_rejection']
    assert set_points(rig.recorder, 1) == []
    assert call(rig, Trigger, 'crossstrip_driver/recover', Trigger.Request()).success
    rig.ready()
    assert call(rig, SetBool, 'crossstrip_driver/enable', SetBool.Request(data=False)).success
    assert rig.until(lambda: all(d.state is State.SWITCH_ON_DISABLED for d in rig.drives))
    assert call(rig, SetBool, 'crossstrip_driver/enable', SetBool.Request(data=True)).success
    rig.ready()
    assert call(rig, Trigger, 'crossstrip_driver/home', Trigger.Request()).success
    rig.ready()


FAULT_KINDS = {
    'emcy': (lambda drive, now: drive.inject_fault(0x4310, now), 'EMCY 0x4310'),
    'heartbeat': (lambda drive, now: setattr(drive.faults, 'silent_heartbeat', True),
                  'heartbeat lost'),
    'stale': (lambda drive, now: setattr(drive.faults, 'frozen_feedback', True),
              'feedback stale'),
}


@pytest.mark.parametrize('kind', sorted(FAULT_KINDS))
def test_faults_are_reported_on_diagnostics(node_rig, kind):
    rig = node_rig().ready()
    inject, text = FAULT_KINDS[kind]
    rig.inject(0, inject)

    def error_reported():
        return any(status.level == DiagnosticStatus.ERROR and text in status.message
                   for array in rig.client.diagnostics for status in array.status)

    assert rig.until(error_reported, timeout=2.0)
    axis = next(status for status in rig.client.diagnostics[-1].status
                if status.name == 'crossstrip_driver: q1')
    axis_values = values(axis)
    assert axis_values['driver_state'] == 'fault'
    assert axis.hardware_id == 'canopen node 1'
    if kind == 'emcy':
        assert axis_values['cia402_state'] in ('fault', 'fault reaction active')
        assert axis_values['last_emcy'].startswith('EMCY 0x4310 excess temperature')
    assert rig.until(lambda: rig.drives[1].state is State.QUICK_STOP_ACTIVE, 1.0)


def run_driver(*ros_args, timeout=30):
    return subprocess.run([sys.executable, '-m', 'crossstrip_ros.nodes.driver_node',
                           '--ros-args', *ros_args], env=environment(), capture_output=True,
                          text=True, timeout=timeout)


@pytest.mark.lab
@pytest.mark.parametrize('ros_args, named', [
    (['-p', 'state_rate:=-5.0'], 'state_rate'),
    (['-p', 'can_bitrate:=fast'], 'can_bitrate'),
    (['-p', 'node_ids:=[1]'], 'node_ids'),
    (['-p', 'q2_limits:=[0.05, 0.02]'], 'q2'),
])
def test_invalid_parameters_stop_the_node_with_one_line(ros_args, named):
    done = run_driver(*ros_args)
    assert done.returncode == 2
    errors = [line for line in done.stderr.splitlines() if 'error' in line.lower()]
    assert len(errors) == 1 and named in errors[0], done.stderr
    assert 'Traceback' not in done.stderr


@pytest.mark.lab
def test_a_misspelt_parameter_stops_the_node_naming_the_nearest_valid_name(tmp_path):
    shared = tmp_path / 'lab.yaml'
    shared.write_text('/**:\n  ros__parameters:\n    length: 0.078\n'      # the stack's: passes
                      'crossstrip_driver:\n  ros__parameters:\n    can_interfce: socketcan\n')
    done = run_driver('--params-file', str(shared))
    assert done.returncode == 2, done.stderr
    assert done.stderr.strip() == (
        f'[driver] error: parameter can_interfce ({shared}) is not a parameter of '
        f'crossstrip_driver; did you mean can_interface? (unknown_parameters:=warn only '
        f'warns, for files shared by several nodes)')
    done = run_driver('-p', 'homing_metod:=17')
    assert done.returncode == 2 and 'did you mean homing_method?' in done.stderr
    # A shared section is judged against every node of the stack: the trajectory's name,
    # misspelt, stops the driver too.
    shared.write_text('/**:\n  ros__parameters:\n    length: 0.078\n    dither_cycels: 3\n')
    done = run_driver('--params-file', str(shared))
    assert done.returncode == 2, done.stderr
    assert done.stderr.strip().startswith(
        f'[driver] error: parameter dither_cycels ({shared}, a /** section) is not a '
        f'parameter of any crossstrip_ros node; did you mean dither_cycles?'), done.stderr


@pytest.mark.lab
def test_unknown_parameters_warn_lets_a_shared_file_pass(tmp_path):
    # Warned of, and the node runs (it fails later for its own reason: no such CAN channel).
    shared = tmp_path / 'lab.yaml'
    shared.write_text('crossstrip_driver:\n  ros__parameters:\n    gripper_force: 2.0\n'
                      '    unknown_parameters: warn\n')
    done = run_driver('--params-file', str(shared), '-p', 'can_interface:=socketcan',
                      '-p', 'can_channel:=nosuchcan0')
    assert done.returncode == 1, done.stderr
    assert 'parameter gripper_force' in done.stderr and 'is not a parameter of' in done.stderr
    assert "cannot open CAN interface 'socketcan'" in done.stderr


@pytest.mark.lab
def test_a_missing_can_interface_is_one_line_and_exit_1():
    done = run_driver('-p', 'can_interface:=socketcan', '-p', 'can_channel:=nosuchcan0')
    assert done.returncode == 1
    assert 'Traceback' not in done.stderr
    errors = [line for line in done.stderr.splitlines() if 'error' in line.lower()]
    assert len(errors) == 1 and "cannot open CAN interface 'socketcan'" in errors[0]


def test_joint_states_reach_reliable_and_best_effort_subscribers(node_rig):
    # Published reliable (as joint_state_broadcaster does): both kinds of subscriber connect.
    from crossstrip_ros.nodes import qos
    from rclpy.qos import qos_profile_sensor_data
    from sensor_msgs.msg import JointState
    rig = node_rig().ready()
    received = {'sensor data': [], 'reliable': []}
    for name, profile in (('sensor data', qos_profile_sensor_data),
                          ('reliable', qos.JOINT_STATES)):
        rig.client.node.create_subscription(JointState, 'joint_states', received[name].append,
                                            profile)
    assert rig.until(lambda: all(len(got) > 5 for got in received.values()))
    assert list(received['sensor data'][-1].position) == pytest.approx([0.0, 0.035])


def test_a_malformed_emcy_shows_on_diagnostics(node_rig, channel):
    import can

    rig = node_rig().ready()
    noise = can.Bus(interface='virtual', channel=channel)
    try:
        noise.send(can.Message(arbitration_id=0x82, data=b'\x10', is_extended_id=False))

        def counted():
            for array in reversed(rig.client.diagnostics):
                for status in array.status:
                    if status.name == 'crossstrip_driver: q2':
                        return values(status).get('malformed_emcys') == '1'
            return False
        assert rig.until(counted, 3.0)
    finally:
        noise.shutdown()
