"""The driver node in-process with real rclpy, against simulated drives on a virtual channel."""

import struct
import subprocess
import sys

from crossstrip_ros.cia402.statemachine import State
from crossstrip_ros.driver.state import DriverState
from crossstrip_ros.testing import call, set_points, values
from crossstrip_ros.testing.processes import environment
from diagnostic_msgs.msg import DiagnosticStatus
import pytest
from std_srvs.srv import SetBool, Trigger
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint


@pytest.fixture
def node_rig(rig):
    def make(**parameters):
        return rig('driver', parameters=parameters)
    return make


def bus_status(rig):
    """Return the values of the driver's bus status in the latest diagnostics, or {}."""
    for array in reversed(rig.client.diagnostics):
        for status in array.status:
            if status.name == 'crossstrip_driver: bus':
                return values(status)
    return {}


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
    assert 150.0 < rate < 230.0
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


def test_joint_trajectory_sends_each_point_in_time(node_rig):
    rig = node_rig().ready()
    points = [JointTrajectoryPoint(positions=[0.001, 0.03]),
              JointTrajectoryPoint(positions=[0.002, 0.03])]
    points[0].time_from_start.nanosec = 100_000_000
    points[1].time_from_start.sec = 1
    sent = rig.recorder.snapshot()[-1][0]
    rig.client.joint_trajectory.publish(JointTrajectory(joint_names=['q1', 'q2'], points=points))
    assert rig.until(lambda: set_points(rig.recorder, 1) == [1000, 2000], timeout=3.0)
    frames = rig.recorder.snapshot(0x201)
    first = next(t for t, _, d in frames if d == struct.pack('<Hi', 0x3F, 1000))
    second = next(t for t, _, d in frames if d == struct.pack('<Hi', 0x3F, 2000))
    assert 0.05 < first - sent < 0.4 and 0.9 < second - sent < 1.3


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
