"""
ros2_control through the topic system: the driver under a stand-in for JointStateTopicSystem.

ros2_control's ``joint_state_topic_hardware_interface/JointStateTopicSystem`` under
joint_trajectory_controller publishes, every controller cycle (100 Hz here), a JointState of
the position commands on the commands topic (ours: ``joint_command``, depth 1), interpolated
along the trajectory (a cubic between points at rest), then the last command while no
trajectory runs (its ``trigger_joint_command_threshold`` -1: always sent). The stand-in here
does that from an rclpy timer; the driver and slide_sim are processes on a hub.
"""

import time

from crossstrip_ros.nodes import qos
from crossstrip_testing.client_lab import ClientLab
from crossstrip_testing.processes import driver_on_hub, start_slide_sim
from crossstrip_testing.rig import call
import numpy as np
import pytest
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from std_srvs.srv import Trigger

pytestmark = pytest.mark.lab      # the tier (doc/tests-and-benchmarks.md)

NAMES = ['q1', 'q2']
RATE = 100.0                      # Hz: the controller's update_rate (ros2_controllers.yaml)
HOME = np.array([0.0, 0.035])
GOAL = np.array([-0.002, 0.040])
DURATION = 2.0                    # s: the trajectory's one segment, from rest to rest
# What we hold the driver to (doc/ros2_control.md): the slides trail the command stream by a
# delay (DDS, the driver's cycle, the drive's own set-point delay) and, that delay taken out,
# keep to it. Measured 2026-12-24: 36-46 ms and 15-23 um idle, 44-46 ms and 24-32 um beside
# two busy processes; the bounds leave room for a busier machine, and are still a fifth of
# the trajectory tolerance config/ros2_controllers.yaml gives the controller (0.5 mm).
MAX_DELAY = 0.1                   # s
MAX_ERROR = 100e-6                # m, with the delay taken out
HOLD_TOLERANCE = 2e-6             # m: where the slides rest against the last command


class TopicSystem:
    """What JointStateTopicSystem publishes under joint_trajectory_controller, at RATE."""

    def __init__(self, node):
        depth_one = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE)
        self.publisher = node.create_publisher(JointState, 'joint_command', depth_one)
        self.segment = None               # (start time, from, to, duration) while one plays
        self.command = None               # the last command, held after the trajectory
        self.sent = []                    # (wall-clock time, command): the driver's stamps' clock
        self.running = False
        node.create_timer(1.0 / RATE, self._tick)

    def play(self, start, goal, duration):
        """Interpolate from ``start`` to ``goal`` over ``duration``, at rest at both ends."""
        self.segment = (time.monotonic(), np.array(start), np.array(goal), duration)
        self.running = True

    def _tick(self):
        if not self.running:
            return
        now = time.monotonic()
        if self.segment is not None:
            began, start, goal, duration = self.segment
            s = min(max((now - began) / duration, 0.0), 1.0)
            self.command = start + (goal - start) * (3 * s * s - 2 * s * s * s)
            if s >= 1.0:
                self.segment = None
        if self.command is None:
            return
        self.publisher.publish(JointState(name=NAMES, position=list(self.command)))
        self.sent.append((time.time(), self.command.copy()))


class TopicSystemLab(ClientLab):
    """slide_sim and the driver as processes on a hub; the stand-in on the client node."""

    def __init__(self, hub):
        self.sim = start_slide_sim(hub.url, stderr=None)
        self.driver = driver_on_hub(hub.url, stderr=None)
        super().__init__('topic_system')
        self.system = TopicSystem(self.client.node)
        # Each joint state by its stamp (when the driver read the feedback, wall clock): what
        # the slides did, without this process's own delay in hearing of it.
        self.received = []                # (stamp, positions)
        self.client.node.create_subscription(
            JointState, 'joint_states',
            lambda msg: self.received.append((msg.header.stamp.sec + msg.header.stamp.nanosec
                                              * 1e-9, np.array(msg.position))),
            qos.JOINT_STATES)

    def processes(self):
        return [self.sim, self.driver]

    def positions(self):
        return self.received[-1][1]


@pytest.fixture
def lab(hub):
    made = TopicSystemLab(hub)
    try:
        made.wait_state('ready', 60.0)
        assert made.until(lambda: made.system.publisher.get_subscription_count() > 0), \
            'the driver never subscribed joint_command'
        yield made
    finally:
        made.close()


def _delay_and_error(sent, received, since, until):
    """Return the delay (s) that best fits the slides to the commands, and the error left."""
    times = np.array([t for t, _ in sent])
    commands = np.array([c for _, c in sent])
    samples = [(t, q) for t, q in received if since <= t <= until]
    best = None
    for delay in np.arange(0.0, 0.2, 0.002):
        errors = []
        for t, q in samples:
            wanted = [np.interp(t - delay, times, commands[:, j]) for j in range(2)]
            errors.append(np.max(np.abs(q - wanted)))
        worst = max(errors)
        if best is None or worst < best[1]:
            best = (delay, worst)
    return best


def test_a_controller_stream_is_followed_held_and_loses_to_a_halt(lab):
    refused_before = int(lab.driver_state()[1].get('rejected_commands', 0))
    lab.system.play(HOME, GOAL, DURATION)
    began = time.time()
    states = []

    def watching(seconds):
        end = time.monotonic() + seconds
        lab.until(lambda: (states.append(lab.driver_state()[0]), time.monotonic() >= end)[1],
                  seconds + 5.0)
    watching(DURATION + 1.0)                    # the segment, then a second of holding
    # Followed: every joint state during the segment within MAX_ERROR of the command stream
    # once the delay is taken out, and the delay itself bounded.
    delay, error = _delay_and_error(lab.system.sent, lab.received, began + 0.1,
                                    began + DURATION)
    assert delay <= MAX_DELAY and error <= MAX_ERROR, (delay, error)
    # Held: the slides at the last command, and no supervision tripped, nothing refused.
    assert np.max(np.abs(lab.positions() - GOAL)) <= HOLD_TOLERANCE, lab.positions()
    assert set(states) == {'ready'}, set(states)
    assert int(lab.driver_state()[1].get('rejected_commands', 0)) == refused_before
    # The stream stops (the controller manager went away): the slides stay where it left them.
    lab.system.running = False
    watching(1.0)
    assert np.max(np.abs(lab.positions() - GOAL)) <= HOLD_TOLERANCE, lab.positions()
    assert set(states) == {'ready'}, set(states)
    # A halt wins over a stream that goes on: the slides brake, the commands are refused.
    lab.system.play(GOAL, HOME, DURATION)
    watching(0.5)
    assert call(lab, Trigger, 'crossstrip_driver/halt', Trigger.Request()).success
    halted_at = lab.positions().copy()
    watching(1.5)
    assert lab.driver_state()[0] == 'halted', lab.driver_state()
    travelled = np.max(np.abs(lab.positions() - halted_at))
    assert travelled < 0.0005, travelled              # braking, then still
    still = lab.positions().copy()
    watching(0.5)
    assert np.max(np.abs(lab.positions() - still)) < 1e-6
    assert int(lab.driver_state()[1].get('rejected_commands', 0)) > refused_before + 10
