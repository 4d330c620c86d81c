"""The kinematics node with real rclpy: backbone, tip pose and markers from joint states."""

import math

from crossstrip_ros.kinematics import CrossStripModel
from crossstrip_ros.kinematics.shapes import quaternion_about_y
import numpy as np
import pytest
from visualization_msgs.msg import Marker

MODEL = CrossStripModel()


def test_quaternion_is_a_rotation_about_y():
    assert quaternion_about_y(0.0).tolist() == [0.0, 0.0, 0.0, 1.0]
    x, y, z, w = quaternion_about_y(math.pi / 2)
    assert (x, z) == (0.0, 0.0) and y == pytest.approx(w) == pytest.approx(math.sqrt(0.5))


@pytest.fixture
def kinematics(rig):
    def make(**parameters):
        run = rig('kinematics', parameters=parameters)
        # Messages sent before discovery matched the node's subscription would be lost.
        client = run.client
        publisher = client.publish_joint_state(['q1', 'q2'], [0.0, 0.03], sec=0)
        assert run.until(lambda: publisher.get_subscription_count() > 0)
        client.publish_joint_state(['q1', 'q2'], [0.0, 0.03], sec=0)
        assert run.until(lambda: client.paths and client.tips and client.markers)
        run.client.paths.clear(), run.client.tips.clear(), run.client.markers.clear()
        return run
    return make


def stamps(paths):
    # The tests' own stamps (seconds since 0); the fixture's warm-up states are stamped on
    # receipt (the wall clock) and may still come in on a busy machine.
    return [(p.header.stamp.sec, p.header.stamp.nanosec) for p in paths
            if p.header.stamp.sec < 1_000_000]


def test_backbone_tip_and_markers_of_one_joint_state(kinematics):
    run = kinematics(backbone_points=21)
    client = run.client
    client.publish_joint_state(['q2', 'q1'], [0.04, 0.003], sec=7, nanosec=5)

    def of_ours(messages):
        # The fixture's own joint states (stamped on receipt) may still be on the way.
        return [m for m in messages if (m.header.stamp.sec, m.header.stamp.nanosec) == (7, 5)]
    assert run.until(lambda: of_ours(client.paths) and of_ours(client.tips) and [
        m for m in client.markers if of_ours(m.markers)])
    path, tip = of_ours(client.paths)[-1], of_ours(client.tips)[-1]
    markers = [m for m in client.markers if of_ours(m.markers)][-1]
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


def test_bad_joint_states_are_ignored(kinematics):
    run = kinematics()
    for names, positions in ((['q1'], [0.001]), (['q1', 'q2'], [math.nan, 0.03]),
                             (['a', 'b'], [0.0, 0.03]), (['q1', 'q2'], [0.001, 0.5])):
        run.client.publish_joint_state(names, positions, sec=2)
    # In order on one topic: once the good state's path is out, the bad ones made none.
    run.client.publish_joint_state(['q1', 'q2'], [0.001, 0.03], sec=3)
    assert run.until(lambda: stamps(run.client.paths))
    assert stamps(run.client.paths) == [(3, 0)]


def test_outputs_are_rate_limited_by_the_joint_state_stamps(kinematics):
    run = kinematics(max_rate=10.0)
    published = []
    for step in range(50):                            # 0.5 s of states 10 ms apart
        stamp = (1, step * 10_000_000)
        run.client.publish_joint_state(['q1', 'q2'], [0.0001 * step, 0.03], *stamp)
        published.append(stamp)
        run.until(lambda: False, timeout=0.01)        # pace: the stream's period, spun throughout
    run.client.publish_joint_state(['q1', 'q2'], [0.0, 0.03], sec=2)     # the last one
    assert run.until(lambda: stamps(run.client.paths)[-1:] == [(2, 0)])
    out = stamps(run.client.paths)[:-1]
    seconds = [sec + nanosec * 1e-9 for sec, nanosec in out]
    # At most one output per 0.1 s of stamps, each for a state that was published.
    assert len(out) >= 3 and set(out) <= set(published)
    assert all(b - a >= 0.1 - 1e-9 for a, b in zip(seconds, seconds[1:]))


def test_joint_states_reach_the_node_from_best_effort_and_reliable_publishers(kinematics):
    # Its subscription is best effort (sensor data): both kinds of publisher connect.
    from crossstrip_ros.nodes import qos
    from rclpy.qos import qos_profile_sensor_data
    from sensor_msgs.msg import JointState
    run = kinematics()
    for second, profile in ((4, qos_profile_sensor_data), (5, qos.JOINT_STATES)):
        publisher = run.client.node.create_publisher(JointState, 'joint_states', profile)
        assert run.until(lambda: publisher.get_subscription_count() > 0)
        msg = JointState(name=['q1', 'q2'], position=[0.001, 0.03])
        msg.header.stamp.sec = second
        publisher.publish(msg)
        assert run.until(lambda: stamps(run.client.paths)[-1:] == [(second, 0)])
