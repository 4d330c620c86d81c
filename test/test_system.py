"""The whole system end to end: tip goals through IK, CAN, simulated drives and kinematics."""

import math
import struct
import time

import can
from crossstrip_ros.kinematics import CrossStripModel
from crossstrip_ros.testbed import Testbed
from diagnostic_msgs.msg import DiagnosticStatus
from geometry_msgs.msg import PointStamped, PoseStamped
from helpers import Recorder, wait_until
from nav_msgs.msg import Path
import pytest
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, QoSProfile
from std_srvs.srv import Trigger

MODEL = CrossStripModel()
TERMINAL = {'succeeded', 'rejected', 'aborted', 'preempted', 'canceled'}
FAST = {'profile_velocity': [0.02, 0.02], 'profile_acceleration': [0.5, 0.5],
        'profile_deceleration': [0.5, 0.5], 'heartbeat_period': 0.02,
        'heartbeat_timeout': 0.15, 'consumer_timeout': 0.15, 'stale_timeout': 0.1}


class System:
    """The testbed and a client node (another node, as a user's stack would be)."""

    def __init__(self, channel, **parameters):
        self.context = rclpy.Context()
        rclpy.init(context=self.context)
        overrides = [Parameter(k, value=v) for k, v in dict(FAST, **parameters).items()]
        self.testbed = Testbed(channel=channel, context=self.context,
                               parameter_overrides=overrides)
        self.recorder_bus = can.Bus(interface='virtual', channel=channel)
        self.recorder = Recorder()
        self.notifier = can.Notifier(self.recorder_bus, [self.recorder], timeout=0.02)
        self.client = rclpy.create_node('user_stack', context=self.context)
        self.statuses, self.paths, self.tips = [], [], []
        latched = QoSProfile(depth=100, durability=DurabilityPolicy.TRANSIENT_LOCAL)
        self.client.create_subscription(DiagnosticStatus, 'goal_status', self.statuses.append,
                                        latched)
        self.client.create_subscription(Path, 'backbone', self.paths.append, latched)
        self.client.create_subscription(PoseStamped, 'tip_pose', self.tips.append, latched)
        self.goals = self.client.create_publisher(PointStamped, 'tip_goal', 10)
        self.executor = SingleThreadedExecutor(context=self.context)
        for node in self.testbed.nodes + [self.client]:
            self.executor.add_node(node)
        self._next_id = 1

    def spin_until(self, predicate, timeout=10.0):
        return wait_until(predicate, timeout, lambda: self.executor.spin_once(timeout_sec=0.005),
                          interval=0.0)

    def ready(self):
        assert self.spin_until(lambda: self.testbed.driver.master.status == 'ready', 5.0)
        return self

    def send(self, x, z, y=0.0, frame='crossstrip_base'):
        goal = PointStamped()
        goal.header.stamp.sec, goal.header.frame_id = self._next_id, frame
        goal.point.x, goal.point.y, goal.point.z = float(x), float(y), float(z)
        self.goals.publish(goal)
        self._next_id += 1
        return f'{goal.header.stamp.sec}.000000000'

    def history(self, goal_id):
        return [s for s in self.statuses if s.hardware_id == goal_id]

    def terminal(self, goal_id):
        ends = [s for s in self.history(goal_id) if s.message in TERMINAL]
        return ends[0] if ends else None

    def wait_terminal(self, goal_id, timeout=15.0):
        assert self.spin_until(lambda: self.terminal(goal_id) is not None, timeout), \
            [s.message for s in self.history(goal_id)]
        return self.terminal(goal_id)

    def close(self):
        self.notifier.stop()
        self.recorder_bus.shutdown()
        self.testbed.close()
        self.executor.shutdown()
        for node in self.testbed.nodes + [self.client]:
            node.destroy_node()
        rclpy.try_shutdown(context=self.context)


def values(status):
    return {kv.key: kv.value for kv in status.values}


@pytest.fixture
def system(channel):
    made = []

    def make(**parameters):
        made.append(System(channel, **parameters).ready())
        return made[-1]

    yield make
    for each in made:
        each.close()


def test_goal_succeeds_with_the_dither_on_the_bus(system):
    run = system()
    x, z = MODEL.tip(0.0025, 0.032)
    mark = time.monotonic()
    goal_id = run.send(x, z)
    done = run.wait_terminal(goal_id)
    assert done.message == 'succeeded' and done.level == DiagnosticStatus.OK
    result = values(done)
    assert float(result['tip_error']) <= 1e-4
    assert float(result['goal_x']) == pytest.approx(x) and result['reason'] == ''
    states = [s.message for s in run.history(goal_id)]
    assert states[:2] == ['accepted', 'executing'] and states.count('succeeded') == 1
    cycles = [values(s)['dither_cycle'] for s in run.history(goal_id) if s.message == 'executing']
    assert cycles == ['0', '1', '2', '3', '4', '5']
    # q1's set-points on the bus: the move, five +/-1 mm cycles, the set point (counts = um).
    q1 = round(float(result['q1']) * 1e6)
    targets = [struct.unpack('<Hi', d)[1] for t, _, d in run.recorder.snapshot(0x201)
               if t >= mark and d[0] == 0x3F]
    assert targets == [q1] + [q1 + 1000, q1 - 1000] * 5 + [q1]
    # The backbone: backbone_points poses from the origin along +z to the tip pose. The
    # kinematics node may publish the final joint state's shape just after the success.

    def at_goal():
        tip = run.paths[-1].poses[-1].pose.position
        return math.hypot(tip.x - x, tip.z - z) <= 1e-4

    assert run.spin_until(at_goal, 1.0)
    path = run.paths[-1]
    assert len(path.poses) == 50 and path.header.frame_id == 'crossstrip_base'
    first, last = path.poses[0].pose, path.poses[-1].pose
    assert (first.position.x, first.position.y, first.position.z) == (0.0, 0.0, 0.0)
    assert (first.orientation.y, first.orientation.w) == (0.0, 1.0)
    # The tip pose published for the same joint state is the path's last pose.
    assert run.spin_until(lambda: any(t.header.stamp == path.header.stamp for t in run.tips),
                          1.0)
    assert last == next(t for t in run.tips if t.header.stamp == path.header.stamp).pose
    assert math.hypot(last.position.x - x, last.position.z - z) <= 1e-4


def test_preemption_cancel_and_bad_goals(system):
    run = system()
    first = run.send(*MODEL.tip(0.003, 0.045))
    assert run.spin_until(lambda: any(s.message == 'executing' for s in run.history(first)))
    second = run.send(*MODEL.tip(-0.002, 0.03))
    assert run.wait_terminal(first).message == 'preempted'
    assert 'preempted by goal' in values(run.terminal(first))['reason']
    assert run.spin_until(lambda: any(s.message == 'executing' for s in run.history(second)))
    client = run.client.create_client(Trigger, 'crossstrip_trajectory/cancel')
    future = client.call_async(Trigger.Request())
    assert run.spin_until(future.done) and future.result().success
    canceled = run.wait_terminal(second)
    assert canceled.message == 'canceled' and canceled.level == DiagnosticStatus.WARN
    for goal, reason in (((0.03, 0.076), 'unreachable'),
                         ((math.nan, 0.07), 'not finite'),
                         ((0.0, 0.07, 0.0, 'world'), "frame 'world'"),
                         ((0.0, 0.07, 0.002), 'out of the bending plane')):
        goal_id = run.send(*goal)
        rejected = run.wait_terminal(goal_id)
        assert rejected.message == 'rejected' and rejected.level == DiagnosticStatus.ERROR
        assert reason in values(rejected)['reason']
    unreachable = values(run.history(str(run._next_id - 4) + '.000000000')[-1])['reason']
    assert 'nearest reachable tip' in unreachable and 'm away' in unreachable


def test_drive_fault_mid_goal_aborts(system):
    run = system()
    goal_id = run.send(*MODEL.tip(0.003, 0.045))
    assert run.spin_until(lambda: any(s.message == 'executing' for s in run.history(goal_id)))
    with run.testbed.host.locked():
        run.testbed.drives[1].inject_fault(0x2310, run.testbed.host.now())
    aborted = run.wait_terminal(goal_id)
    assert aborted.message == 'aborted' and 'EMCY 0x2310' in values(aborted)['reason']
    rejected = run.wait_terminal(run.send(*MODEL.tip(0.001, 0.03)))
    assert rejected.message == 'rejected' and 'driver fault' in values(rejected)['reason']


def test_testbed_process_takes_goals_from_another_process():
    """`ros2 run crossstrip_ros testbed` in its own process; the goal comes from this one."""
    import os
    import subprocess
    import sys
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    process = subprocess.Popen([sys.executable, '-m', 'crossstrip_ros.testbed', '--ros-args',
                                '-p', 'profile_velocity:=[0.02, 0.02]',
                                '-p', 'profile_acceleration:=[0.5, 0.5]',
                                '-p', 'profile_deceleration:=[0.5, 0.5]'],
                               env=dict(os.environ, PYTHONPATH=root),
                               stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    context = rclpy.Context()
    rclpy.init(context=context)
    node = rclpy.create_node('other_process', context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    statuses, states = [], []
    latched = QoSProfile(depth=100, durability=DurabilityPolicy.TRANSIENT_LOCAL)
    node.create_subscription(DiagnosticStatus, 'goal_status', statuses.append, latched)
    from sensor_msgs.msg import JointState
    node.create_subscription(JointState, 'joint_states', states.append, 10)
    goals = node.create_publisher(PointStamped, 'tip_goal', 10)

    def spin_until(predicate, timeout):
        return wait_until(predicate, timeout, lambda: executor.spin_once(timeout_sec=0.01),
                          interval=0.0)

    try:
        # Ready: joint states flow and q2 reads its homed value, the trajectory node listens.
        assert spin_until(lambda: states and goals.get_subscription_count() > 0
                          and abs(states[-1].position[1] - 0.035) < 1e-9, 30.0)
        spin_until(lambda: False, 0.5)
        goal = PointStamped()
        goal.header.stamp.sec, goal.header.frame_id = 42, 'crossstrip_base'
        goal.point.x, goal.point.z = (float(v) for v in MODEL.tip(-0.002, 0.03))
        goals.publish(goal)
        assert spin_until(lambda: any(s.hardware_id == '42.000000000'
                                      and s.message == 'succeeded' for s in statuses), 30.0)
    finally:
        process.terminate()
        process.wait(20)
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown(context=context)
    assert process.returncode == 0
