"""The kinematics node with real rclpy: backbone, tip pose and markers from joint states."""

import math

from crossstrip_ros.kinematics import CrossStripModel
from crossstrip_ros.kinematics.shapes import quaternion_about_y, sheath_segments
from crossstrip_ros.nodes.kinematics_node import KinematicsNode
from geometry_msgs.msg import PoseStamped
from helpers import wait_until
from nav_msgs.msg import Path
import numpy as np
import pytest
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, QoSProfile
from sensor_msgs.msg import JointState
from visualization_msgs.msg import Marker, MarkerArray

MODEL = CrossStripModel()


def test_quaternion_is_a_rotation_about_y():
    assert quaternion_about_y(0.0).tolist() == [0.0, 0.0, 0.0, 1.0]
    x, y, z, w = quaternion_about_y(math.pi / 2)
    assert (x, z) == (0.0, 0.0) and y == pytest.approx(w) == pytest.approx(math.sqrt(0.5))


def test_sheath_cylinders_tile_the_backbone():
    points = MODEL.backbone(0.003, 0.04, 11)
    centres, quaternions, lengths = sheath_segments(points)
    assert centres.shape == (10, 3) and quaternions.shape == (10, 4)
    assert np.sum(lengths) == pytest.approx(MODEL.length, rel=1e-3)    # chords of short arcs
    assert np.all(centres[:, 1] == 0.0)


class Bench:
    def __init__(self, **parameters):
        self.context = rclpy.Context()
        rclpy.init(context=self.context)
        self.node = KinematicsNode(context=self.context, parameter_overrides=[
            Parameter(k, value=v) for k, v in parameters.items()])
        self.client = rclpy.create_node('kinematics_client', context=self.context)
        latched = QoSProfile(depth=100, durability=DurabilityPolicy.TRANSIENT_LOCAL)
        self.paths, self.tips, self.markers = [], [], []
        self.client.create_subscription(Path, 'backbone', self.paths.append, latched)
        self.client.create_subscription(PoseStamped, 'tip_pose', self.tips.append, latched)
        self.client.create_subscription(MarkerArray, 'backbone_markers', self.markers.append,
                                        latched)
        self.joints = self.client.create_publisher(JointState, 'joint_states', 10)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.executor.add_node(self.client)

    def publish(self, names, positions, sec=1, nanosec=0):
        # Messages sent before discovery matched the node's subscription would be lost.
        assert self.spin_until(lambda: self.joints.get_subscription_count() > 0)
        msg = JointState(name=names, position=positions)
        msg.header.stamp.sec, msg.header.stamp.nanosec = sec, nanosec
        self.joints.publish(msg)

    def spin_until(self, predicate, timeout=2.0):
        return wait_until(predicate, timeout, lambda: self.executor.spin_once(timeout_sec=0.01),
                          interval=0.0)

    def close(self):
        self.executor.shutdown()
        self.node.destroy_node()
        self.client.destroy_node()
        rclpy.try_shutdown(context=self.context)


@pytest.fixture
def bench():
    made = []

    def make(**parameters):
        made.append(Bench(**parameters))
        return made[-1]

    yield make
    for each in made:
        each.close()


def test_backbone_tip_and_markers_of_one_joint_state(bench):
    run = bench(backbone_points=21)
    run.publish(['q2', 'q1'], [0.04, 0.003], sec=7, nanosec=5)
    assert run.spin_until(lambda: run.paths and run.tips and run.markers)
    path, tip, markers = run.paths[-1], run.tips[-1], run.markers[-1]
    assert path.header.frame_id == 'crossstrip_base'
    assert (path.header.stamp.sec, path.header.stamp.nanosec) == (7, 5)
    expected = MODEL.backbone(0.003, 0.04, 21)
    assert len(path.poses) == 21
    for pose, (x, z, phi) in zip(path.poses, expected):
        assert (pose.pose.position.x, pose.pose.position.y, pose.pose.position.z) == \
            pytest.approx((x, 0.0, z), abs=1e-15)
        o = pose.pose.orientation
        assert (o.x, o.y, o.z, o.w) == pytest.approx(
            (0.0, math.sin(phi / 2), 0.0, math.cos(phi / 2)), abs=1e-15)
    assert tip.pose == path.poses[-1].pose
    assert (tip.pose.position.x, tip.pose.position.z) == pytest.approx(
        tuple(MODEL.tip(0.003, 0.04)), abs=1e-15)
    kinds = {}
    for marker in markers.markers:
        kinds.setdefault(marker.ns, []).append(marker)
        assert marker.header.frame_id == 'crossstrip_base'
        assert (marker.header.stamp.sec, marker.header.stamp.nanosec) == (7, 5)
    sheath = kinds['sheath'][0]
    assert sheath.type == Marker.SPHERE_LIST and len(sheath.points) == 21
    assert sheath.scale.x == pytest.approx(0.0045)           # the real outer diameter
    np.testing.assert_allclose([(p.x, p.z) for p in sheath.points], expected[:, :2],
                               atol=1e-15)
    assert kinds['crossover_disc'][0].type == Marker.CYLINDER
    crossover = kinds['crossover_disc'][0]
    (x, z, phi), = MODEL.backbone_at(0.003, 0.04, [0.04])
    assert (crossover.pose.position.x, crossover.pose.position.z) == pytest.approx((x, z))
    assert crossover.scale.x == pytest.approx(0.0036) and crossover.scale.z == \
        pytest.approx(0.00128)
    assert kinds['tip_disc'][0].pose == tip.pose


def test_bad_joint_states_are_ignored(bench):
    run = bench()
    for names, positions in ((['q1'], [0.001]), (['q1', 'q2'], [math.nan, 0.03]),
                             (['a', 'b'], [0.0, 0.03]), (['q1', 'q2'], [0.001, 0.5])):
        run.publish(names, positions)
    run.spin_until(lambda: False, timeout=0.3)
    assert run.paths == []
    run.publish(['q1', 'q2'], [0.001, 0.03])
    assert run.spin_until(lambda: run.paths)


def test_outputs_are_rate_limited_by_the_joint_state_stamps(bench):
    run = bench(max_rate=10.0)
    for step in range(20):                            # 20 states 10 ms apart: 0.2 s of data
        run.publish(['q1', 'q2'], [0.0001 * step, 0.03], sec=1, nanosec=step * 10_000_000)
    run.spin_until(lambda: False, timeout=0.5)
    stamps = [p.header.stamp.nanosec for p in run.paths]
    assert stamps == [0, 100_000_000]
