"""
``ros2 run crossstrip_ros kinematics``: node ``crossstrip_kinematics``.

Backbone, tip and RViz markers from the measured joints.
"""

import math
import sys

from crossstrip_ros.kinematics import CrossStripModel
from crossstrip_ros.kinematics.shapes import poses, quaternion_about_y, sheath_segments
from crossstrip_ros.nodes.lifecycle import run
from crossstrip_ros.nodes.parameters import declare_all, ParameterSpec
from geometry_msgs.msg import Pose, PoseStamped
from nav_msgs.msg import Path
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile
from sensor_msgs.msg import JointState
from visualization_msgs.msg import Marker, MarkerArray

NAME = 'kinematics'
SUMMARY = ('Runs node crossstrip_kinematics: for each joint state (at most max_rate per second) '
           'publishes the backbone as a path from s = 0 to s = L, the tip pose, and markers of '
           'the sheath, the crossover disc and the tip disc for RViz, all in base_frame and '
           'stamped with the joint state.')
TOPICS = (
    'subscribes joint_states (sensor_msgs/JointState): measured q1, q2 (m)',
    'publishes  backbone (nav_msgs/Path): backbone_points equally spaced poses, s = 0 ... L',
    'publishes  tip_pose (geometry_msgs/PoseStamped): the pose at s = L',
    'publishes  backbone_markers (visualization_msgs/MarkerArray): sheath, crossover, tip disc',
)
PARAMETERS = (
    ParameterSpec('length', 0.078, 'centreline length L of the sheath (m)', 1e-4, 10.0),
    ParameterSpec('sheath_inner_diameter', 0.004, 'inner diameter d of the sheath (m)', 1e-5,
                  1.0),
    ParameterSpec('sheath_outer_diameter', 0.0045, 'outer diameter of the sheath, for markers '
                  '(m)', 1e-5, 1.0),
    ParameterSpec('disc_diameter', 0.0036, 'diameter of the crossover and tip discs (m)', 1e-5,
                  1.0),
    ParameterSpec('disc_thickness', 0.00128, 'thickness of the discs (m)', 1e-6, 1.0),
    ParameterSpec('base_frame', 'crossstrip_base', 'frame of every output'),
    ParameterSpec('joint_names', ['q1', 'q2'], 'names of q1 and q2 in joint_states'),
    ParameterSpec('backbone_points', 50, 'poses in the backbone path (s = 0 ... L inclusive)', 2,
                  100000),
    ParameterSpec('max_rate', 100.0, 'at most this many outputs per second (Hz)', 0.01,
                  100000.0),
)


def _to_pose(position, quaternion):
    pose = Pose()
    pose.position.x, pose.position.y, pose.position.z = (float(v) for v in position)
    o = pose.orientation
    o.x, o.y, o.z, o.w = (float(v) for v in quaternion)
    return pose


class KinematicsNode(Node):
    """Node crossstrip_kinematics."""

    def __init__(self, **node_kwargs):
        super().__init__('crossstrip_kinematics', **node_kwargs)
        self.values = declare_all(self, PARAMETERS)
        self.model = CrossStripModel(self.values['length'], self.values['sheath_inner_diameter'])
        self.joint_names = list(self.values['joint_names'])
        if len(self.joint_names) != 2:
            raise ValueError(f'parameter joint_names must name q1 and q2, got '
                             f'{self.joint_names}')
        self._min_period = 1.0 / self.values['max_rate']
        self._last = -math.inf
        latched = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL)
        self.backbone = self.create_publisher(Path, 'backbone', latched)
        self.tip_pose = self.create_publisher(PoseStamped, 'tip_pose', latched)
        self.markers = self.create_publisher(MarkerArray, 'backbone_markers', latched)
        self.create_subscription(JointState, 'joint_states', self._on_joint_state,
                                 QoSProfile(depth=10))

    def _on_joint_state(self, msg):
        try:
            q1, q2 = (msg.position[list(msg.name).index(name)] for name in self.joint_names)
        except (ValueError, IndexError):
            self.get_logger().warning(f'joint_states without {self.joint_names} positions: '
                                      'ignored', throttle_duration_sec=5.0)
            return
        if not (math.isfinite(q1) and math.isfinite(q2)) or not 0.0 <= q2 <= self.model.length:
            self.get_logger().warning(f'joint_states with q1={q1}, q2={q2}: ignored',
                                      throttle_duration_sec=5.0)
            return
        stamp = msg.header.stamp
        seconds = stamp.sec + stamp.nanosec * 1e-9
        if seconds == 0.0:
            stamp = self.get_clock().now().to_msg()
            seconds = stamp.sec + stamp.nanosec * 1e-9
        if seconds - self._last < self._min_period and seconds >= self._last:
            return
        self._last = seconds
        self.publish(q1, q2, stamp)

    def publish(self, q1, q2, stamp):
        """Publish the backbone, the tip and the markers of one configuration."""
        points = self.model.backbone(q1, q2, self.values['backbone_points'])
        positions, quaternions = poses(points)
        frame = self.values['base_frame']
        path = Path()
        path.header.stamp, path.header.frame_id = stamp, frame
        for position, quaternion in zip(positions, quaternions):
            pose = PoseStamped()
            pose.header = path.header
            pose.pose = _to_pose(position, quaternion)
            path.poses.append(pose)
        self.backbone.publish(path)
        tip = PoseStamped()
        tip.header = path.header
        tip.pose = path.poses[-1].pose
        self.tip_pose.publish(tip)
        self.markers.publish(self._markers(q1, q2, points, stamp, frame))

    def _markers(self, q1, q2, points, stamp, frame):
        values = self.values
        array = MarkerArray()

        def cylinder(namespace, number, position, quaternion, diameter, height, rgba):
            marker = Marker(type=Marker.CYLINDER, action=Marker.ADD, ns=namespace, id=number)
            marker.header.stamp = stamp
            marker.header.frame_id = frame
            marker.pose = _to_pose(position, quaternion)
            marker.scale.x = marker.scale.y = float(diameter)
            marker.scale.z = float(max(height, 1e-6))
            marker.color.r, marker.color.g, marker.color.b, marker.color.a = rgba
            array.markers.append(marker)

        centres, orientations, lengths = sheath_segments(points)
        for number, (centre, orientation, length) in enumerate(zip(centres, orientations,
                                                                   lengths)):
            cylinder('sheath', number, centre, orientation, values['sheath_outer_diameter'],
                     length, (0.85, 0.85, 0.9, 0.6))
        for namespace, s, rgba in (('crossover_disc', q2, (0.2, 0.5, 1.0, 1.0)),
                                   ('tip_disc', self.model.length, (1.0, 0.4, 0.1, 1.0))):
            (x, z, phi), = self.model.backbone_at(q1, q2, [s])
            cylinder(namespace, 0, (x, 0.0, z), quaternion_about_y(phi),
                     values['disc_diameter'], values['disc_thickness'], rgba)
        return array

    def close(self):
        """Nothing to release."""


def main(argv=None):
    """Entry point of ``ros2 run crossstrip_ros kinematics``."""
    return run(KinematicsNode, argv, NAME, SUMMARY, PARAMETERS, TOPICS)


if __name__ == '__main__':
    sys.exit(main())
