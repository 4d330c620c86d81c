"""
Node ``crossstrip_tracker``: the testbed's simulated optical tracker, and the robot it sees.

It builds the plant -- the physical robot (``config/plant.yaml``) or the ideal one -- drives it
from the simulated slides' true positions, and publishes ``tip_measured`` as a Polaris-class
tracker would: at ``tracker_rate``, with ``tracker_noise`` (3-D RMS) and ``tracker_latency``,
each point stamped with the time it was taken, in ``crossstrip_base``. Runs inside the testbed
(it needs the simulated drives of its process).
"""

from crossstrip_ros.nodes import qos
from crossstrip_ros.nodes.lifetime import destroyed_if_it_fails
from crossstrip_ros.nodes.parameters import declare_all, ParameterSpec
from crossstrip_ros.plant import IdealRobot, PhysicalRobot, PlantParameters
from crossstrip_ros.plant.tracker import SlideLink, Tracker
from crossstrip_ros.resources import shared_file
from geometry_msgs.msg import PointStamped
from rclpy.node import Node
from rclpy.time import Time

PARAMETERS = (
    ParameterSpec('plant', 'physical', "the robot behind the slides: 'physical' (friction, "
                  "length change, out-of-plane motion, ...) or 'ideal' (the paper's model)"),
    ParameterSpec('plant_file', '', "the physical robot's parameters (YAML); '' = the shipped "
                  'config/plant.yaml'),
    ParameterSpec('tracker_rate', 60.0, 'tip_measured frames per second (Hz)', 1.0, 1000.0),
    ParameterSpec('tracker_noise', 0.00025, 'RMS of the 3-D tracker error (m)', 0.0, 0.01),
    ParameterSpec('tracker_latency', 0.02, 'from a frame to its delivery (s)', 0.0, 1.0),
    ParameterSpec('tracker_seed', -1, 'seed of the tracker noise (-1: a new one each run)', -1,
                  2 ** 31 - 1),
    ParameterSpec('base_frame', 'crossstrip_base', 'frame of tip_measured (the robot base)'),
)
TOPICS = (
    'publishes  tip_measured (geometry_msgs/PointStamped): the tip as the simulated tracker '
    'sees it',
)


def build_plant(values):
    """Return the plant the parameters ask for; raise ValueError naming what is wrong."""
    if values['plant'] == 'ideal':
        return IdealRobot()
    if values['plant'] != 'physical':
        raise ValueError(f"parameter plant must be 'physical' or 'ideal', got "
                         f"{values['plant']!r}")
    path = values['plant_file'] or shared_file('config/plant.yaml')
    try:
        return PhysicalRobot(PlantParameters.from_yaml(path))
    except (OSError, ValueError, TypeError) as error:
        raise ValueError(f'parameter plant_file {path!r}: {error}') from None


class TrackerNode(Node):
    """Node crossstrip_tracker (in the testbed)."""

    def __init__(self, drives, counts_per_meter, offsets, **node_kwargs):
        super().__init__('crossstrip_tracker', **node_kwargs)
        with destroyed_if_it_fails(self):
            self.values = declare_all(self, PARAMETERS)
            self.link = SlideLink(build_plant(self.values), drives, counts_per_meter, offsets)
            seed = self.values['tracker_seed']
            self.tracker = Tracker(self.link.tip, self.values['tracker_rate'],
                                   self.values['tracker_noise'], self.values['tracker_latency'],
                                   None if seed < 0 else seed)
            self.tip_measured = self.create_publisher(PointStamped, 'tip_measured',
                                                      qos.JOINT_STATES)
            self.timer = self.create_timer(1.0 / self.values['tracker_rate'], self._on_frame)
            self.get_logger().info(
                f"simulated tracker on the {self.values['plant']} robot: tip_measured at "
                f"{self.values['tracker_rate']:g} Hz, {self.values['tracker_noise'] * 1e3:g} mm "
                f"RMS, {self.values['tracker_latency'] * 1e3:g} ms latency")

    def _on_frame(self):
        now = self.get_clock().now().nanoseconds
        self.tracker.acquire(now * 1e-9)
        for stamp, (x, y, z) in self.tracker.due(now * 1e-9):
            msg = PointStamped()
            msg.header.stamp = Time(nanoseconds=round(stamp * 1e9)).to_msg()
            msg.header.frame_id = self.values['base_frame']
            msg.point.x, msg.point.y, msg.point.z = float(x), float(y), float(z)
            self.tip_measured.publish(msg)

    def probe_marks(self, s_nominal):
        """Return the points at nominal arc lengths as a tracked probe would digitise them."""
        return self.tracker.probe(self.link.marks(s_nominal))

    def close(self):
        """Nothing to release (the testbed detaches the link)."""
