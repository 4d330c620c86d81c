"""The driver node in-process with real rclpy, against simulated drives on a virtual channel."""

import os
import struct
import subprocess
import sys
import time

import can
from crossstrip_ros.cia402.statemachine import State
from crossstrip_ros.nodes.driver_node import DriverNode
from crossstrip_ros.slide_sim import DriveHost, SimulatedDrive
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from helpers import wait_until
import pytest
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState
from std_srvs.srv import SetBool, Trigger
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
FAST = {'heartbeat_period': 0.02, 'heartbeat_timeout': 0.15, 'consumer_timeout': 0.15,
        'stale_timeout': 0.1, 'boot_timeout': 0.5, 'sdo_timeout': 0.25,
        'profile_velocity': [0.02, 0.02], 'profile_acceleration': [0.5, 0.5],
        'profile_deceleration': [0.5, 0.5]}


class NodeRig:
    """Simulated drives, the driver node, and a client node, on one rclpy context."""

    def __init__(self, channel, recorder, **parameters):
        self.recorder = recorder
        self.sim_bus = can.Bus(interface='virtual', channel=channel)
        now = time.monotonic()
        self.drives = [SimulatedDrive(1, now=now), SimulatedDrive(2, now=now)]
        self.host = DriveHost(self.sim_bus, self.drives).start()
        self.context = rclpy.Context()
        rclpy.init(context=self.context)
        overrides = [Parameter(k, value=v) for k, v in
                     dict(FAST, can_channel=channel, **parameters).items()]
        self.bus = can.Bus(interface='virtual', channel=channel)
        self.node = DriverNode(bus=self.bus, context=self.context, parameter_overrides=overrides)
        self.client = rclpy.create_node('test_client', context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.executor.add_node(self.client)
        self.states, self.diagnostics = [], []
        self.client.create_subscription(JointState, 'joint_states', self.states.append, 10)
        self.client.create_subscription(DiagnosticArray, 'diagnostics', self.diagnostics.append,
                                        10)
        self.command = self.client.create_publisher(JointState, 'joint_command', 10)
        self.trajectory = self.client.create_publisher(JointTrajectory, 'joint_trajectory', 10)

    def spin_until(self, predicate, timeout=3.0):
        return wait_until(predicate, timeout, lambda: self.executor.spin_once(timeout_sec=0.005),
                          interval=0.0)

    def ready(self):
        assert self.spin_until(lambda: self.node.master.status == 'ready'), \
            self.node.master.describe()
        return self

    def call(self, service_type, name, request):
        client = self.client.create_client(service_type, f'crossstrip_driver/{name}')
        assert client.wait_for_service(timeout_sec=2.0)
        future = client.call_async(request)
        assert self.spin_until(future.done)
        return future.result()

    def send(self, names, positions):
        self.command.publish(JointState(name=names, position=positions))

    def rpdos(self, node_id):
        return [data for _, _, data in self.recorder.snapshot(0x200 + node_id)]

    def close(self):
        self.node.close()
        self.executor.shutdown()
        self.node.destroy_node()
        self.client.destroy_node()
        rclpy.try_shutdown(context=self.context)
        self.bus.shutdown()
        self.host.stop()
        self.sim_bus.shutdown()


@pytest.fixture
def node_rig(channel, recorder):
    made = []

    def make(**parameters):
        made.append(NodeRig(channel, recorder, **parameters))
        return made[-1]

    yield make
    for rig in made:
        rig.close()


def test_joint_states_at_the_state_rate(node_rig):
    rig = node_rig(state_rate=200.0).ready()
    rig.states.clear()
    start = time.monotonic()
    rig.spin_until(lambda: time.monotonic() - start > 0.5, timeout=1.0)
    rate = len(rig.states) / (time.monotonic() - start)
    assert 150.0 < rate < 230.0
    last = rig.states[-1]
    assert list(last.name) == ['q1', 'q2']
    assert list(last.position) == pytest.approx([0.0, 0.035])     # homed at q2's offset
    assert list(last.velocity) == [0.0, 0.0]


def test_joint_command_moves_the_slides(node_rig):
    rig = node_rig().ready()
    rig.send(['q2', 'q1'], [0.04, -0.002])
    assert rig.spin_until(lambda: rig.states and list(rig.states[-1].position) == pytest.approx(
        [-0.002, 0.04], abs=1e-9))
    assert struct.pack('<Hi', 0x3F, -2000) in rig.rpdos(1)
    assert struct.pack('<Hi', 0x3F, 5000) in rig.rpdos(2)      # (0.04 - 0.035) * 1e6


@pytest.mark.parametrize('names, positions', [
    (['q1'], [float('nan')]),
    (['q1'], [0.0041]),
    (['q2'], [0.0199]),
    (['q3'], [0.001]),
    (['q1', 'q2'], [0.001]),
    (['q1', 'q1'], [0.001, 0.002]),
    ([], []),
])
def test_bad_joint_commands_never_reach_the_bus(node_rig, names, positions):
    rig = node_rig().ready()
    before = len(rig.rpdos(1)) + len(rig.rpdos(2))
    rig.send(names, positions)
    rig.spin_until(lambda: False, timeout=0.2)
    assert len(rig.rpdos(1)) + len(rig.rpdos(2)) == before
    assert rig.node.master.status == 'ready'


def test_joint_trajectory_sends_each_point_in_time(node_rig):
    rig = node_rig().ready()
    points = [JointTrajectoryPoint(positions=[0.001, 0.03]),
              JointTrajectoryPoint(positions=[0.002, 0.03])]
    points[0].time_from_start.nanosec = 100_000_000
    points[1].time_from_start.sec = 1
    sent = time.monotonic()
    rig.trajectory.publish(JointTrajectory(joint_names=['q1', 'q2'], points=points))
    assert rig.spin_until(lambda: struct.pack('<Hi', 0x3F, 2000) in rig.rpdos(1), timeout=3.0)
    frames = rig.recorder.snapshot(0x201)
    first = next(t for t, _, d in frames if d == struct.pack('<Hi', 0x3F, 1000))
    second = next(t for t, _, d in frames if d == struct.pack('<Hi', 0x3F, 2000))
    assert 0.05 < first - sent < 0.4 and 0.9 < second - sent < 1.3


def test_trajectory_with_a_bad_point_is_rejected_whole(node_rig):
    rig = node_rig().ready()
    points = [JointTrajectoryPoint(positions=[0.001]), JointTrajectoryPoint(positions=[0.009])]
    points[1].time_from_start.sec = 1
    before = len(rig.rpdos(1))
    rig.trajectory.publish(JointTrajectory(joint_names=['q1'], points=points))
    rig.spin_until(lambda: False, timeout=0.3)
    assert len(rig.rpdos(1)) == before


def test_halt_enable_and_recover_services(node_rig):
    rig = node_rig().ready()
    response = rig.call(Trigger, 'halt', Trigger.Request())
    assert response.success
    assert rig.spin_until(lambda: all(d.state is State.QUICK_STOP_ACTIVE for d in rig.drives))
    before = len(rig.rpdos(1))
    rig.send(['q1'], [0.001])
    rig.spin_until(lambda: False, timeout=0.2)
    assert all(d[:2] != struct.pack('<H', 0x3F) for d in rig.rpdos(1)[before:])
    assert rig.call(Trigger, 'recover', Trigger.Request()).success
    rig.ready()
    assert rig.call(SetBool, 'enable', SetBool.Request(data=False)).success
    assert rig.spin_until(lambda: all(d.state is State.SWITCH_ON_DISABLED for d in rig.drives))
    assert rig.call(SetBool, 'enable', SetBool.Request(data=True)).success
    rig.ready()
    assert rig.call(Trigger, 'home', Trigger.Request()).success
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
    with rig.host.locked():
        inject(rig.drives[0], rig.host.now())

    def error_reported():
        return any(status.level == DiagnosticStatus.ERROR and text in status.message
                   for array in rig.diagnostics for status in array.status)

    assert rig.spin_until(error_reported, timeout=1.0)
    axis = next(status for status in rig.diagnostics[-1].status
                if status.name == 'crossstrip_driver: q1')
    values = {kv.key: kv.value for kv in axis.values}
    assert values['driver_state'] == 'fault'
    assert axis.hardware_id == 'canopen node 1'
    if kind == 'emcy':
        assert values['cia402_state'] in ('fault', 'fault reaction active')
        assert values['last_emcy'].startswith('EMCY 0x4310 excess temperature')
    assert rig.spin_until(lambda: rig.drives[1].state is State.QUICK_STOP_ACTIVE, 1.0)


def run_driver(*ros_args, timeout=20):
    env = dict(os.environ, PYTHONPATH=ROOT)
    return subprocess.run([sys.executable, '-m', 'crossstrip_ros.nodes.driver_node',
                           '--ros-args', *ros_args], env=env, capture_output=True, text=True,
                          timeout=timeout)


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
