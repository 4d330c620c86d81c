"""
``ros2 run crossstrip_ros kinematics``: node ``crossstrip_kinematics``.

Backbone, tip and RViz markers from the measured joints.
"""

import math
import sys

from crossstrip_ros.kinematics.shapes import disc_poses, poses, quaternion_about_y
from crossstrip_ros.nodes import qos
from crossstrip_ros.nodes.lifetime import destroyed_if_it_fails
from crossstrip_ros.nodes.logs import after_shutdown
from crossstrip_ros.nodes.parameters import accepted, declare_all, model_from, \
    ParameterSpec, proposed, ROBOT_PARAMETERS, settable
from crossstrip_ros.nodes.process import run
from crossstrip_ros.validation import is_finite_number
from geometry_msgs.msg import Point, PoseStamped
from nav_msgs.msg import Path
from rclpy.node import Node
from sensor_msgs.msg import JointState
from visualization_msgs.msg import Marker, MarkerArray

NAME = 'kinematics'
SUMMARY = ('Runs node crossstrip_kinematics: for each joint state (at most max_rate per second; '
           'joints that stand still once a second) publishes the backbone as a path from s = 0 '
           'to s = L, the tip pose, and markers of the sheath, the crossover disc and the tip '
           'disc for RViz, all in base_frame and stamped with the joint state.')
TOPICS = (
    'subscribes joint_states (sensor_msgs/JointState): measured q1, q2 (m)',
    'publishes  backbone (nav_msgs/Path): backbone_points equally spaced poses, s = 0 ... L',
    'publishes  tip_pose (geometry_msgs/PoseStamped): the pose at s = L',
    'publishes  backbone_markers (visualization_msgs/MarkerArray): sheath (sphere list of the',
    '           outer diameter), crossover disc, tip disc (cylinders)',
)
# Joints that stand still are published again at most this often (s, by the stamps): the shape
# is latched, and an idle testbed spent a third of a core on 50 identical backbones a second.
HOLD_PERIOD = 1.0

PARAMETERS = ROBOT_PARAMETERS + (
    ParameterSpec('sheath_outer_diameter', 0.0045, 'outer diameter of the sheath, for markers '
                  '(m)', 1e-5, 1.0),
    ParameterSpec('disc_diameter', 0.0036, 'diameter of the crossover and tip discs (m)', 1e-5,
                  1.0),
    ParameterSpec('disc_thickness', 0.00128, 'thickness of the discs (m)', 1e-6, 1.0),
    ParameterSpec('base_frame', 'crossstrip_base', 'frame of every output'),
    ParameterSpec('joint_names', ['q1', 'q2'], 'names of q1 and q2 in joint_states'),
    settable('backbone_points', 50, 'poses in the backbone path (s = 0 ... L inclusive)', 2,
             100000),
    settable('max_rate', 100.0, 'at most this many outputs per second (Hz)', 0.01,
             100000.0),
)


def _set_pose(pose, position, quaternion):
    p, o = pose.position, pose.orientation
    p.x, p.y, p.z = position
    o.x, o.y, o.z, o.w = quaternion


class KinematicsNode(Node):
    """Node crossstrip_kinematics."""

    def __init__(self, **node_kwargs):
        super().__init__('crossstrip_kinematics', **node_kwargs)
        with destroyed_if_it_fails(self):
            self.values = declare_all(self, PARAMETERS)
            self.model = model_from(self.values)
            self.joint_names = list(self.values['joint_names'])
            if len(self.joint_names) != 2:
                raise ValueError(f'parameter joint_names must name q1 and q2, got '
                                 f'{self.joint_names}')
            self._min_period = 1.0 / self.values['max_rate']
            self._last = -math.inf
            self._last_joints = None
            self.backbone = self.create_publisher(Path, 'backbone', qos.LATCHED)
            self.tip_pose = self.create_publisher(PoseStamped, 'tip_pose', qos.LATCHED)
            self.markers = self.create_publisher(MarkerArray, 'backbone_markers', qos.LATCHED)
            self._build_messages()
            self.create_subscription(JointState, 'joint_states', self._on_joint_state,
                                     qos.SENSOR_STREAM)
            self.add_on_set_parameters_callback(self._on_set_parameters)
            m = self.model
            self.get_logger().info(
                f"publishing backbone ({self.values['backbone_points']} poses), tip_pose and "
                f"backbone_markers in {self.values['base_frame']} from joint_states "
                f"({', '.join(self.joint_names)}), at most {self.values['max_rate']:g} Hz; model "
                f'L {m.length} m, d {m.sheath_inner_diameter} m, length_change {m.length_change}, '
                f'q1_offset {m.q1_offset} m, q2_offset {m.q2_offset} m, base_rotation '
                f'{m.base_rotation} rad')

    def _on_set_parameters(self, parameters):
        """Apply a new rate or number of backbone poses (ranges checked by their descriptors)."""
        self.values = proposed(self.values, parameters)
        self._min_period = 1.0 / self.values['max_rate']
        self._last_joints = None        # the next joint state shows the new settings
        self._build_messages()
        return accepted(self.get_logger(), parameters)

    def _on_joint_state(self, msg):
        try:
            q1, q2 = (msg.position[list(msg.name).index(name)] for name in self.joint_names)
        except (ValueError, IndexError):
            self.get_logger().warning(f'joint_states without {self.joint_names} positions: '
                                      'ignored', throttle_duration_sec=5.0)
            return
        if not (is_finite_number(q1) and is_finite_number(q2)) or not (
                0.0 <= q2 - self.model.q2_offset <= self.model.centreline_length(q1)):
            self.get_logger().warning(f'joint_states with q1={q1}, q2={q2}: ignored',
                                      throttle_duration_sec=5.0)
            return
        stamp = msg.header.stamp
        seconds = stamp.sec + stamp.nanosec * 1e-9
        if seconds == 0.0:
            stamp = self.get_clock().now().to_msg()
            seconds = stamp.sec + stamp.nanosec * 1e-9
        period = self._min_period
        if (q1, q2) == self._last_joints:
            period = max(period, HOLD_PERIOD)
        if seconds - self._last < period and seconds >= self._last:
            return
        self._last, self._last_joints = seconds, (q1, q2)
        self.publish(q1, q2, stamp)

    def publish(self, q1, q2, stamp):
        """Publish the backbone, the tip and the markers of one configuration."""
        points = self.model.backbone(q1, q2, self.values['backbone_points'])
        positions, quaternions = poses(points)
        path = self._path
        path.header.stamp = stamp
        # One Path, updated in place: building 50 new PoseStamped per message costs more than
        # the kinematics.
        for pose, position, quaternion in zip(path.poses, positions.tolist(),
                                              quaternions.tolist()):
            pose.header.stamp = stamp
            _set_pose(pose.pose, position, quaternion)
        self.backbone.publish(path)
        tip = self._tip
        tip.header.stamp = stamp
        _set_pose(tip.pose, positions[-1].tolist(), quaternions[-1].tolist())
        self.tip_pose.publish(tip)
        self.markers.publish(self._update_markers(q1, q2, positions, stamp))

    def _build_messages(self):
        frame, values = self.values['base_frame'], self.values
        self._path = Path()
        self._path.header.frame_id = frame
        for _ in range(values['backbone_points']):
            pose = PoseStamped()
            pose.header.frame_id = frame
            self._path.poses.append(pose)
        self._tip = PoseStamped()
        self._tip.header.frame_id = frame

        def marker(namespace, kind, diameter, height, rgba):
            item = Marker(type=kind, action=Marker.ADD, ns=namespace, id=0)
            item.header.frame_id = frame
            item.scale.x = item.scale.y = float(diameter)
            item.scale.z = float(height)
            item.color.r, item.color.g, item.color.b, item.color.a = rgba
            item.pose.orientation.w = 1.0
            return item

        # The sheath: a sphere list along the backbone, spheres of the outer diameter spaced
        # far closer than it, reads as a tube in RViz; the discs are thin cylinders.
        self._sheath = marker('sheath', Marker.SPHERE_LIST, values['sheath_outer_diameter'],
                              values['sheath_outer_diameter'], (0.85, 0.85, 0.9, 0.6))
        self._sheath.points = [Point() for _ in range(values['backbone_points'])]
        self._discs = [marker(namespace, Marker.CYLINDER, values['disc_diameter'],
                              values['disc_thickness'], rgba)
                       for namespace, rgba in (('crossover_disc', (0.2, 0.5, 1.0, 1.0)),
                                               ('tip_disc', (1.0, 0.4, 0.1, 1.0)))]
        self._markers = MarkerArray(markers=[self._sheath] + self._discs)

    def _update_markers(self, q1, q2, positions, stamp):
        self._sheath.header.stamp = stamp
        for point, (x, _, z) in zip(self._sheath.points, positions.tolist()):
            point.x, point.z = x, z
        ends = disc_poses(self.model, q1, q2)
        for disc, (x, z, phi), quaternion in zip(self._discs, ends.tolist(),
                                                 quaternion_about_y(ends[:, 2]).tolist()):
            disc.header.stamp = stamp
            _set_pose(disc.pose, (x, 0.0, z), quaternion)
        return self._markers

    def close(self):
        """Say that the node stops (nothing to release)."""
        after_shutdown(self.get_logger()).info('stopped')     # rosout may be gone (a signal)


def main(argv=None):
    """Entry point of ``ros2 run crossstrip_ros kinematics``."""
    return run(KinematicsNode, argv, NAME, SUMMARY, PARAMETERS, TOPICS)


if __name__ == '__main__':
    sys.exit(main())
