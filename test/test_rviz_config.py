"""config/crossstrip.rviz: RViz opens on the robot, in its frame, on the stack's own topics."""

from pathlib import Path

from crossstrip_ros.nodes import kinematics_node
import yaml

CONFIG = Path(__file__).resolve().parents[1] / 'config' / 'crossstrip.rviz'
# display class -> the message type it shows (rviz_default_plugins)
SHOWS = {'rviz_default_plugins/MarkerArray': 'visualization_msgs/MarkerArray',
         'rviz_default_plugins/Path': 'nav_msgs/Path',
         'rviz_default_plugins/Pose': 'geometry_msgs/PoseStamped',
         'rviz_default_plugins/PointStamped': 'geometry_msgs/PointStamped'}
# what the stack publishes there, and whether the topic is latched (transient local)
TOPICS = {'backbone_markers': ('visualization_msgs/MarkerArray', True),
          'backbone': ('nav_msgs/Path', True), 'tip_pose': ('geometry_msgs/PoseStamped', True),
          'tip_goal': ('geometry_msgs/PointStamped', False),
          'tip_measured': ('geometry_msgs/PointStamped', False)}


def test_rviz_opens_in_the_robots_frame_on_its_topics_with_their_qos():
    manager = yaml.safe_load(CONFIG.read_text())['Visualization Manager']
    base_frame = next(s.default for s in kinematics_node.PARAMETERS if s.name == 'base_frame')
    assert manager['Global Options']['Fixed Frame'] == base_frame == 'crossstrip_base'
    shown = {d['Topic']['Value']: d for d in manager['Displays'] if 'Topic' in d}
    assert set(shown) == set(TOPICS)
    for topic, (message, latched) in TOPICS.items():
        display = shown[topic]
        assert SHOWS[display['Class']] == message, topic
        # Relative names: a namespaced robot is shown with rviz2's own namespace.
        assert not topic.startswith('/')
        # A late RViz gets the latched shape only if it asks for transient local.
        assert (display['Topic']['Durability Policy'] == 'Transient Local') == latched, topic
    # The tracker's stream is best effort (it may be); a reliable subscription would miss it.
    assert shown['tip_measured']['Topic']['Reliability Policy'] == 'Best Effort'
