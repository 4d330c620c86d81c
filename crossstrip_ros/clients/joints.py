"""
A client that drives the slides to joint configurations and measures the tip, as a lab does.

Used by ``calibrate`` and the paper's experiment. It runs in a script's main thread while the
node spins elsewhere (:func:`spinning`): every wait is on a condition its callbacks notify,
with a deadline. Each configuration is reached as a tip goal is -- the move, the hysteresis
dither (q1 +/- amplitude for ``cycles`` cycles, :func:`plan_dither`), the set point -- and the
tip is then the mean of ``samples`` frames of ``tip_measured`` taken after arrival.
"""

from contextlib import contextmanager
import threading
import time

from crossstrip_ros.driver.state import DriverState
from crossstrip_ros.nodes import qos
from crossstrip_ros.trajectory.closed_loop import in_plane_error  # noqa: F401 - re-exported
from crossstrip_ros.trajectory.dither import plan_dither
from crossstrip_ros.validation import is_finite_number
from diagnostic_msgs.msg import DiagnosticStatus
from geometry_msgs.msg import PointStamped
import numpy as np
from sensor_msgs.msg import JointState

# driver_state messages after which no commanded motion goes on
_MOTION_ENDED = tuple(str(s) for s in (DriverState.HALTED, DriverState.FAULT,
                                       DriverState.STOPPED))


class TrackerError(RuntimeError):
    """No usable measurement came: the message says what arrived instead."""


@contextmanager
def spinning(executor):
    """Spin ``executor`` in a thread for the body of a with-statement."""
    stop = threading.Event()

    def spin():
        while not stop.is_set():
            executor.spin_once(timeout_sec=0.05)

    thread = threading.Thread(target=spin, daemon=True)
    thread.start()
    try:
        yield executor
    finally:
        stop.set()
        thread.join(5.0)


class JointClient:
    """
    Joint commands out; joint states and ``tip_measured`` in (on a node of the caller's).

    Parameters
    ----------
    node : rclpy.node.Node
    joint_names : (str, str)
    frame : str
        The frame tip_measured must be in; frames other than this are ignored and counted.
    position_tolerance, velocity_tolerance : float
        Arrival: every joint this close (m) and slower than this (m/s).

    """

    def __init__(self, node, joint_names=('q1', 'q2'), frame='crossstrip_base',
                 position_tolerance=2e-6, velocity_tolerance=1e-4):
        self.node = node
        self.joint_names = list(joint_names)
        self.frame = frame
        self.position_tolerance = position_tolerance
        self.velocity_tolerance = velocity_tolerance
        self._changed = threading.Condition()
        self._joints = None          # (q1, q2, v1, v2)
        self._tips = []              # (stamp s, x, y, z) in frame, since the last clear
        self._last_frame = None      # time.monotonic() of the last usable tip_measured frame
        self.driver_state = None     # (message, reason) of the driver's latched state
        self.ignored = {'other frame': 0, 'not finite': 0}
        self.other_frames = set()
        self.commands = node.create_publisher(JointState, 'joint_command', qos.COMMANDS)
        node.create_subscription(JointState, 'joint_states', self._on_joint_state,
                                 qos.SENSOR_STREAM)
        node.create_subscription(PointStamped, 'tip_measured', self._on_tip, qos.SENSOR_STREAM)
        node.create_subscription(DiagnosticStatus, 'driver_state', self._on_driver_state,
                                 qos.DRIVER_STATE)

    # -- callbacks: store and notify ----------------------------------------------------

    def _on_joint_state(self, msg):
        try:
            index = [list(msg.name).index(name) for name in self.joint_names]
            values = [msg.position[i] for i in index] + (
                [msg.velocity[i] for i in index] if len(msg.velocity) == len(msg.name)
                else [0.0, 0.0])
        except (ValueError, IndexError):
            return
        with self._changed:
            self._joints = tuple(values)
            self._changed.notify_all()

    def _on_driver_state(self, msg):
        reason = next((kv.value for kv in msg.values if kv.key == 'reason'), '')
        with self._changed:
            self.driver_state = (msg.message, reason)
            self._changed.notify_all()

    def _on_tip(self, msg):
        point = (msg.point.x, msg.point.y, msg.point.z)
        with self._changed:
            if msg.header.frame_id != self.frame:
                self.ignored['other frame'] += 1
                self.other_frames.add(msg.header.frame_id)
                self.node.get_logger().warning(
                    f"tip_measured in frame '{msg.header.frame_id}' ignored (expected "
                    f"'{self.frame}')", throttle_duration_sec=5.0)
                return
            if not all(is_finite_number(v) for v in point):
                self.ignored['not finite'] += 1
                self.node.get_logger().warning(f'tip_measured {point} is not finite: ignored',
                                               throttle_duration_sec=5.0)
                return
            stamp = msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9
            self._tips.append((stamp, *point))
            self._last_frame = time.monotonic()
            self._changed.notify_all()

    # -- the procedure (the caller's thread) --------------------------------------------

    @property
    def joints(self):
        """Return the last joint state (q1, q2, v1, v2), or None."""
        with self._changed:
            return self._joints

    def _wait(self, predicate, timeout):
        deadline = time.monotonic() + timeout
        with self._changed:
            while not predicate():
                remaining = deadline - time.monotonic()
                if remaining <= 0.0:
                    return False
                self._changed.wait(remaining)
            return True

    def wait_ready(self, timeout=30.0):
        """Wait until the driver says ready; raise RuntimeError with its state if not."""
        if not self._wait(lambda: self.driver_state is not None
                          and self.driver_state[0] == 'ready', timeout):
            state = self.driver_state
            if state is None:
                raise RuntimeError(f'no driver_state within {timeout:g} s: is '
                                   'crossstrip_driver running?')
            detail = f' ({state[1]})' if state[1] else ''
            raise RuntimeError(f'the driver is not ready after {timeout:g} s: '
                               f'{state[0]}{detail}')

    def _arrived(self, q1, q2):
        joints = self._joints
        return joints is not None and abs(joints[0] - q1) <= self.position_tolerance \
            and abs(joints[1] - q2) <= self.position_tolerance \
            and abs(joints[2]) <= self.velocity_tolerance \
            and abs(joints[3]) <= self.velocity_tolerance

    def _stopped_by_driver(self):
        state = self.driver_state
        return state is not None and state[0] in _MOTION_ENDED

    def move(self, q1, q2, timeout=30.0):
        """
        Command (q1, q2) and wait until the slides are there; raise RuntimeError if not.

        A driver that leaves ``ready`` for a state that ends motion (a fault, a halt, a stop)
        ends the wait at once, and the error gives its state and reason.
        """
        self.commands.publish(JointState(name=self.joint_names, position=[float(q1), float(q2)]))
        target = f'q1 {q1 * 1e3:.3f} mm, q2 {q2 * 1e3:.3f} mm'
        if not self._wait(lambda: self._arrived(q1, q2) or self._stopped_by_driver(), timeout):
            raise RuntimeError(f'the slides did not reach {target} within {timeout} s (last '
                               f'joint state {self.joints}); is the driver ready?')
        with self._changed:
            if self._arrived(q1, q2):
                return
            state, reason = self.driver_state      # the wait ended on it: it is set
        raise RuntimeError(f'the driver ended the move: {reason or state}; the slides '
                           f'stopped short of {target} (last joint state {self.joints})')

    def reach(self, q1, q2, dither=(0.001, 5), q1_limits=(-0.004, 0.004), approach=None,
              timeout=30.0):
        """
        Reach (q1, q2) as a tip goal would: approach, move, dither, set point.

        ``approach`` (m), when given, first moves q1 to q1 + approach (clipped to the limits):
        the side the configuration is reached from. ``dither`` is (amplitude, cycles), or
        None for no dither.
        """
        if approach:
            self.move(min(max(q1 + approach, q1_limits[0]), q1_limits[1]), q2, timeout)
        self.move(q1, q2, timeout)
        if dither is not None:
            for a, b in plan_dither(q1, q2, dither[0], dither[1], q1_limits):
                self.move(a, b, timeout)

    def measure(self, samples=30, timeout=5.0):
        """
        Return the mean and spread of the next ``samples`` frames of tip_measured.

        Only frames taken (stamped) from now on count: a tracker's latency would otherwise
        hand in frames of the robot still moving. Returns (mean (x, y, z), standard deviation
        (x, y, z)); raises TrackerError when the frames do not come within ``timeout``
        (saying what came instead).
        """
        since = self.node.get_clock().now().nanoseconds * 1e-9
        with self._changed:
            self._tips = []

        def taken():
            return [tip for tip in self._tips if tip[0] >= since]

        if not self._wait(lambda: len(taken()) >= samples, timeout):
            with self._changed:
                got = len(taken())
            raise TrackerError(self.describe_missing(got, samples, timeout))
        with self._changed:
            points = np.array(taken()[:samples])[:, 1:]
        return points.mean(axis=0), points.std(axis=0)

    def describe_missing(self, got, samples, timeout):
        """Say why a measurement is missing (the frames that came, the ones ignored)."""
        parts = [f'{got} of {samples} tip_measured frames in {self.frame} within {timeout} s']
        if self._last_frame is None and not any(self.ignored.values()):
            parts.append('none has come at all: is the tracker running?')
        elif self._last_frame is not None and time.monotonic() - self._last_frame > timeout:
            parts.append(f'the last came {time.monotonic() - self._last_frame:.1f} s ago: the '
                         'tracker stopped')
        if self.ignored['other frame']:
            parts.append(f"{self.ignored['other frame']} ignored in frame(s) "
                         f'{sorted(self.other_frames)}')
        if self.ignored['not finite']:
            parts.append(f"{self.ignored['not finite']} ignored as not finite")
        return '; '.join(parts)
