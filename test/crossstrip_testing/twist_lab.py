"""
A teleoperation lab: the stack as processes, a client streaming tip_twist here.

slide_sim, the driver and the trajectory node run as processes on a hub; the client streams
tip_twist at 100 Hz and records what comes back.

Used by ``test_tip_twist.py`` and ``bench/bench_servo.py``. The tip is the model's, of the
measured joints: the ideal plant.
"""

import math
import time

from crossstrip_ros.kinematics import CrossStripModel
from crossstrip_ros.nodes import qos
from crossstrip_testing.client_lab import ClientLab
from crossstrip_testing.isolation import claim_domain
from crossstrip_testing.processes import driver_on_hub, ros_args, start_node, start_slide_sim
from crossstrip_testing.rig import values
import numpy as np

MODEL = CrossStripModel()
START = (0.002, 0.025)              # well away from the singular configurations


def seconds(stamp):
    return stamp.sec + stamp.nanosec * 1e-9


class TwistLab(ClientLab):
    """slide_sim, driver and trajectory processes on a hub; a twist stream from here."""

    def __init__(self, hub, motion, **trajectory):
        from diagnostic_msgs.msg import DiagnosticArray
        from geometry_msgs.msg import TwistStamped
        from sensor_msgs.msg import JointState
        from trajectory_msgs.msg import JointTrajectory

        self.sim = start_slide_sim(hub.url, stderr=None)
        # A domain of its own: a lab shared by a module's tests outlives other labs' tests.
        domain = claim_domain()
        self.env = env = {'ROS_DOMAIN_ID': str(domain)}    # for a client process of a test
        super().__init__('teleop_client', domain)
        parameters = dict({'dither_enabled': False}, **trajectory)
        self.trajectory = start_node('trajectory', *ros_args(parameters),
                                     stderr=None, env=env)
        # The driver's own supervision values: the servo is judged with what a lab runs.
        self.driver = driver_on_hub(hub.url, *ros_args(motion), stderr=None, env=env)
        node = self.client.node
        self.twists = node.create_publisher(TwistStamped, 'tip_twist', qos.COMMANDS)
        self.servo = []                 # the servo's statuses on diagnostics
        node.create_subscription(DiagnosticArray, 'diagnostics', self._on_diagnostics,
                                 qos.DIAGNOSTICS)
        self.streaming = None           # (vx, vz, frame, angular z) sent every 10 ms while set
        self.sent = []                  # when each twist was published (time.monotonic)
        self.trajectories = []          # when each joint_trajectory came (time.monotonic)
        self.trajectory_msgs = []       # and what it was
        node.create_subscription(JointTrajectory, 'joint_trajectory', self._on_trajectory,
                                 qos.COMMANDS)
        # Every joint state, not the client's latest 2000: marks into it stay valid.
        self.joints = []
        node.create_subscription(JointState, 'joint_states', self._on_joints, qos.JOINT_STATES)
        node.create_timer(0.01, self._stream)
        self._refused_at_reset = 0

    def processes(self):
        return [self.sim, self.trajectory, self.driver]

    def reset(self, motion, start=START):
        """
        Make the lab as a new one for a test: ready, ``motion``'s profile, the tip at ``start``.

        The records (servo statuses, what was sent, trajectories, joint states) start empty.

        Between tests, instead of new processes: the profile is a run-time parameter of the
        driver, a halt or fault is recovered, and what the driver refused so far is the count
        a test's own refusals are judged from (``refused_since_reset``).
        """
        from std_srvs.srv import Trigger

        from crossstrip_testing.rig import call

        self.streaming = None
        if self.driver_state()[0] != 'ready':
            recovered = call(self, Trigger, 'crossstrip_driver/recover', Trigger.Request(),
                             30.0)
            assert recovered.success, f'the lab did not recover: {recovered.message}'
        self.wait_state('ready')
        self.set_parameters('crossstrip_driver', motion)
        self.go(start)
        self.servo, self.sent, self.trajectories, self.trajectory_msgs = [], [], [], []
        self.joints = self.joints[-1:]
        self._refused_at_reset = int(self.driver_state()[1].get('rejected_commands', 0))
        return self

    def refused_since_reset(self):
        """Return how many commands the driver refused since the last reset."""
        return int(self.driver_state()[1].get('rejected_commands', 0)) - self._refused_at_reset

    def _on_diagnostics(self, msg):
        self.servo += [s for s in msg.status if s.name == 'crossstrip_trajectory: servo']

    def _on_joints(self, msg):
        self.joints.append(msg)

    def _on_trajectory(self, msg):
        self.trajectories.append(time.monotonic())
        self.trajectory_msgs.append(msg)

    def _stream(self):
        if self.streaming is not None:
            self.publish(*self.streaming)

    def publish(self, vx, vz, frame='crossstrip_base', angular_z=0.0):
        from geometry_msgs.msg import TwistStamped

        msg = TwistStamped()
        msg.header.frame_id = frame
        msg.header.stamp = self.client.node.get_clock().now().to_msg()
        msg.twist.linear.x, msg.twist.linear.z = float(vx), float(vz)
        msg.twist.angular.z = float(angular_z)
        self.sent.append(time.monotonic())
        self.twists.publish(msg)

    def go(self, q, timeout=30.0):
        """Send the tip to the joints ``q`` by a goal (again while the node hears no driver)."""
        assert self.until(lambda: self.client.goals.get_subscription_count() > 0 and
                          self.twists.get_subscription_count() > 0, timeout)
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            goal = self.client.send_goal(*(float(v) for v in MODEL.tip(*q)))
            assert self.until(lambda: self.client.terminal(goal) is not None, timeout)
            end = self.client.terminal(goal)
            if end.message == 'succeeded':
                return end
            assert values(end)['reason'].startswith(('driver not ready', 'no driver_state',
                                                     'no current joint')), values(end)
            self.until(lambda: False, 0.2)      # backoff: before the goal again
        raise AssertionError('the trajectory node never took a goal')

    def stream(self, vx, vz, duration, **how):
        """Stream a twist for ``duration`` s; return the joint states that came meanwhile."""
        mark = len(self.joints)
        self.streaming = (vx, vz) + tuple(how.get(k, d) for k, d in
                                          (('frame', 'crossstrip_base'), ('angular_z', 0.0)))
        self.until(lambda: False, duration)     # duration: the stream's
        self.streaming = None
        return self.joints[mark:]

    def states(self):
        return [values(s)['state'] for s in self.servo]

    def settle(self, seconds=0.5):
        """Wait, then return the joint states of the last of it."""
        mark = len(self.joints)
        self.until(lambda: False, seconds)      # duration: the settling asked for
        return self.joints[mark:]

    def rest_position(self, seconds=0.3):
        """
        Settle, assert the slides are at rest, and return where (q1, q2).

        Not the last joint state in when a goal's result comes: that one may predate its arrival.
        """
        rest = self.settle(seconds)[-1]
        assert max(abs(v) for v in rest.velocity[:2]) <= 1e-4, rest.velocity
        return rest.position[:2]


def tips(states):
    return np.array([MODEL.tip(*s.position[:2]) for s in states])


def tip_speeds(states, window=0.15):
    """
    Return the model tip's speed (m/s) over each span of ``window`` s of joint states.

    Measured by their stamps, chord over time. Not state to state: a joint state's position
    is its latest TPDO's, up to a TPDO period old, and over 10 ms that jitter alone doubles or
    halves the speed; over 0.15 s it is within a few per cent.
    """
    stamps = np.array([s.header.stamp.sec + s.header.stamp.nanosec * 1e-9 for s in states])
    points = tips(states)
    speeds = []
    for first, start in enumerate(stamps):
        last = int(np.searchsorted(stamps, start + window))
        if last >= len(stamps):
            break
        speeds.append(math.dist(points[last], points[first]) / (stamps[last] - start))
    return np.array(speeds)


def line_check(path, start_tip, velocity):
    """Return (largest distance from the line, distance gone along it) of tips (x, z) (m)."""
    relative = np.asarray(path) - start_tip
    unit = np.array(velocity) / math.hypot(*velocity)
    lateral = np.abs(relative[:, 0] * unit[1] - relative[:, 1] * unit[0])
    return float(lateral.max()), float(relative[-1] @ unit)


class RigStream:
    """
    A twist stream at 100 Hz into an in-process rig ('system'), and the plant's true tip.

    The stream runs on a thread of its own: the rig's executor, busy with five nodes, the
    drives and the plant, fires a timer of its client a few times a second only. The true tip
    is sampled by that timer (the plant's lock is busy with the drives' host).
    """

    def __init__(self, rig):
        from geometry_msgs.msg import TwistStamped

        self.rig, self.node = rig, rig.client.node
        self.twists = self.node.create_publisher(TwistStamped, 'tip_twist', qos.COMMANDS)
        self.plant = rig.testbed.tracker.link
        self.true_tips = []
        self.sent = 0
        self.node.create_timer(0.01, self._sample)

    def _sample(self):
        tip = self.plant.tip()
        self.true_tips.append((tip[0], tip[2]))

    def _run(self, velocity, until):
        from geometry_msgs.msg import TwistStamped

        while time.monotonic() < until:
            msg = TwistStamped()
            msg.header.stamp = self.node.get_clock().now().to_msg()
            msg.header.frame_id = 'crossstrip_base'
            msg.twist.linear.x, msg.twist.linear.z = (float(v) for v in velocity)
            self.twists.publish(msg)
            self.sent += 1
            time.sleep(0.01)                # pace: the stream's 100 Hz

    def stream(self, velocity, duration, settle=0.4):
        """Stream ``velocity`` (vx, vz) for ``duration`` s; return the true tips (x, z) since."""
        import threading

        self._sample()
        mark = len(self.true_tips) - 1
        sender = threading.Thread(target=self._run, args=(velocity, time.monotonic() + duration))
        sender.start()
        self.rig.until(lambda: not sender.is_alive(), duration + 5.0)
        sender.join()
        self.rig.until(lambda: False, settle)   # duration: the settling asked for
        self._sample()
        return np.array(self.true_tips[mark:])
