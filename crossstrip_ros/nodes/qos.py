"""
The QoS of every stream, chosen by its convention and named once.

Publishers offer what the common subscribers of their kind ask for, and our subscriptions ask
for no more than the common publishers offer, so that each connects to the other profile too:

- ``joint_states``: published reliable, volatile, depth 10 -- what ros2_control's
  joint_state_broadcaster offers (the system default), so reliable subscribers (topic-based
  hardware bridges, robot_state_publisher) and best-effort ones (sensor-data QoS) both connect.
  Subscribed best effort, depth 5 (sensor data): the latest state is what counts, and a
  best-effort subscription accepts reliable and best-effort publishers alike.
- commands (``joint_command``, ``joint_trajectory``, ``tip_goal``): reliable, volatile,
  depth 10, like ``ros2 topic pub`` and controllers: a command is never dropped on the way.
- ``diagnostics``: reliable, volatile, depth 10, as diagnostic_aggregator subscribes.
- ``goal_status``: reliable, transient local, depth 100: a late client sees recent goals.
- state a late joiner needs (``backbone``, ``tip_pose``, ``backbone_markers``): reliable,
  transient local, depth 1.
- ``tip_measured``: a tracker's stream; subscribed best effort like joint states.
- ``driver_state``: reliable, transient local, depth 1, with a liveliness lease (below).
"""

from rclpy.duration import Duration
from rclpy.qos import DurabilityPolicy, HistoryPolicy, LivelinessPolicy, QoSProfile, \
    ReliabilityPolicy

JOINT_STATES = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE,
                          durability=DurabilityPolicy.VOLATILE)
SENSOR_STREAM = QoSProfile(depth=5, history=HistoryPolicy.KEEP_LAST,
                           reliability=ReliabilityPolicy.BEST_EFFORT,
                           durability=DurabilityPolicy.VOLATILE)
COMMANDS = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.VOLATILE)
DIAGNOSTICS = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.VOLATILE)
GOAL_STATUS = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)
LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)

# ``driver_state``: latched, and alive only while the driver's control cycle runs: the driver
# asserts the topic's liveliness from its cycle (every DRIVER_STATE_ASSERT s), so a process that
# dies or hangs lapses within the lease, and its subscribers hear of it from rclpy's liveliness
# event, not at a timeout of their own. (Automatic liveliness lapsed here with the driver
# alive: rmw_fastrtps does not assert it often enough for a lease under a second.)
DRIVER_STATE_LEASE = 0.75          # s
DRIVER_STATE_ASSERT = 0.1          # s
DRIVER_STATE = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                          durability=DurabilityPolicy.TRANSIENT_LOCAL,
                          liveliness=LivelinessPolicy.MANUAL_BY_TOPIC,
                          liveliness_lease_duration=Duration(seconds=DRIVER_STATE_LEASE))
