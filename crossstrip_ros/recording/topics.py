"""
The robot's topics, as a recording or a live view takes them: type and QoS of each.

What our nodes publish (doc/interfaces.md), subscribed as our own subscribers do: reliable
where the publisher is (a recording keeps every message), transient local where the
publisher latches its last message.
"""

# topic -> (type, QoS profile name in crossstrip_ros.nodes.qos)
TOPICS = {
    'joint_states': ('sensor_msgs/msg/JointState', 'JOINT_STATES'),
    'joint_command': ('sensor_msgs/msg/JointState', 'COMMANDS'),
    'joint_trajectory': ('trajectory_msgs/msg/JointTrajectory', 'COMMANDS'),
    'tip_goal': ('geometry_msgs/msg/PointStamped', 'COMMANDS'),
    'goal_status': ('diagnostic_msgs/msg/DiagnosticStatus', 'GOAL_STATUS'),
    'move_tip/_action/feedback': ('crossstrip_interfaces/action/MoveTip_FeedbackMessage',
                                  'COMMANDS'),
    'move_tip/_action/status': ('action_msgs/msg/GoalStatusArray', 'LATCHED'),
    'tip_twist': ('geometry_msgs/msg/TwistStamped', 'SENSOR_STREAM'),
    'tip_pose': ('geometry_msgs/msg/PoseStamped', 'LATCHED'),
    'backbone': ('nav_msgs/msg/Path', 'LATCHED'),
    'backbone_markers': ('visualization_msgs/msg/MarkerArray', 'LATCHED'),
    'tip_measured': ('geometry_msgs/msg/PointStamped', 'SENSOR_STREAM'),
    'driver_state': ('diagnostic_msgs/msg/DiagnosticStatus', 'LATCHED'),
    'diagnostics': ('diagnostic_msgs/msg/DiagnosticArray', 'DIAGNOSTICS'),
}

# The topics whose publishers keep their last message for a late subscriber (a state, not a
# stream): a live view hands that message to a viewer that subscribes later.
LATCHED = frozenset(topic for topic, (_, profile) in TOPICS.items() if profile == 'LATCHED')


def offered_qos_yaml(profile):
    """Return the QoS as rosbag2 writes a channel's offered_qos_profiles (one profile)."""
    return ('- history: keep_last\n'
            f'  depth: {profile.depth}\n'
            f'  reliability: {profile.reliability.name.lower()}\n'
            f'  durability: {profile.durability.name.lower()}\n')
