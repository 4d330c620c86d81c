"""
One rig for every test and benchmark that needs the stack.

Simulated drives on a virtual CAN channel, a recorder of that channel, and as much of the stack
above them as asked for:

``stack='master'``
    a :class:`SlideMaster` on its own bus, stepped by :meth:`Rig.until` (no ROS);
``stack='driver'``
    the driver node and a client node on one rclpy context and executor;
``stack='system'``
    the testbed's three nodes (driver, kinematics, trajectory) and a client node;
``stack='kinematics'``
    the kinematics node alone and a client node that plays the driver (no drives).

Waits are on what is expected to happen: the master is stepped whenever a frame arrives, ROS
executors spin until a predicate holds, and every wait has a deadline that only a failure hits.
"""

from collections import deque
import time

import can
from crossstrip_ros.driver import AxisConfig, MasterConfig, SlideMaster
from crossstrip_ros.driver.state import DriverState
from crossstrip_ros.slide_sim import DEFAULT_EDS, VirtualDrives
from crossstrip_ros.trajectory.goals import TERMINAL
from crossstrip_testing.can_tools import close_recorder, open_recorder

# Supervision and motion fast enough for tests, with the margins of a busy machine.
FAST_MASTER = {'heartbeat_period': 0.02, 'heartbeat_timeout': 0.15, 'consumer_timeout': 0.3,
               'feedback_period': 0.005, 'stale_timeout': 0.1, 'boot_timeout': 0.5,
               'boot_retries': 2, 'sdo_timeout': 0.25, 'homing_timeout': 5.0}
FAST_MOTION = {'profile_velocity': [0.02, 0.02], 'profile_acceleration': [0.5, 0.5],
               'profile_deceleration': [0.5, 0.5]}
FAST_NODES = dict(FAST_MOTION, **{k: v for k, v in FAST_MASTER.items()
                                  if k not in ('feedback_period', 'homing_timeout')})
# The system stack runs five nodes, the drives and the plant on one interpreter: the shapes at
# 20 Hz (not 100) leave the drives' host and the driver the CPU that the tests judge them by,
# and its supervision has the margins of a busy machine (that one process can stall for a few
# tenths of a second beside other work; the tests of supervision itself use the driver stack).
SYSTEM_STACK = {'max_rate': 20.0, 'joint_states_timeout': 2.0}
SYSTEM_SUPERVISION = {'heartbeat_timeout': 0.5, 'consumer_timeout': 1.0, 'stale_timeout': 0.3}
# The benchmarks measure detection with the tight values (FAST_NODES) on the system stack.
TIGHT_SUPERVISION = {name: FAST_NODES[name] for name in SYSTEM_SUPERVISION}


def slide_axes(eds=DEFAULT_EDS, **overrides):
    """Return the two AxisConfigs of the rig (q1 at 0 m, q2 offset 35 mm), with overrides."""
    q1 = {'joint': 'q1', 'node_id': 1, 'eds': eds, 'counts_per_meter': 1e6,
          'limits': (-0.004, 0.004), 'velocity': 0.02, 'acceleration': 0.5, 'deceleration': 0.5}
    q2 = dict(q1, joint='q2', node_id=2, offset=0.035, limits=(0.020, 0.050))
    q1.update(overrides.get('q1', {}))
    q2.update(overrides.get('q2', {}))
    return (AxisConfig(**q1), AxisConfig(**q2))


def spin_until(executor, predicate, timeout):
    """Spin ``executor`` until ``predicate()`` holds or ``timeout`` s pass; return it."""
    deadline = time.monotonic() + timeout
    while not predicate() and time.monotonic() < deadline:
        executor.spin_once(timeout_sec=0.01)
    return predicate()


def values(status):
    """Return the KeyValues of a DiagnosticStatus as a dict."""
    return {kv.key: kv.value for kv in status.values}


class Rig:
    """
    Simulated drives, a recorder, and the stack a test needs (see the module docstring).

    Parameters
    ----------
    channel : str
        A virtual CAN channel of the test's own.
    stack : str
        'master', 'driver' or 'system'.
    parameters : dict
        ROS parameter overrides (driver and system), on top of FAST_NODES.
    master : dict
        MasterConfig overrides (master stack), on top of FAST_MASTER.
    axes : tuple of AxisConfig
        The master stack's axes (default :func:`slide_axes`).
    positions : tuple of int
        The slides' power-on positions (counts).
    eds : str or tuple of str
        The simulated drives' dictionaries.
    before_start : callable
        Called with the rig before the master starts (master stack), e.g. to inject a fault.
    fast_supervision : bool
        ROS stacks: the tests' short heartbeat and timeouts (FAST_NODES); False keeps the
        driver's defaults and speeds up only the motion (FAST_MOTION).
    absolute_encoder : bool
        The simulated drives' encoders keep their readings through a power cycle.

    """

    def __init__(self, channel, stack='master', parameters=None, master=None, axes=None,
                 positions=(0, 0), eds=DEFAULT_EDS, home_on_start=True, before_start=None,
                 fast_supervision=True, absolute_encoder=False, with_tracker=True):
        self.channel = channel
        self.stack = stack
        self.events = []
        self.with_tracker = with_tracker
        self.master = self.node = self.testbed = self.client = self.executor = None
        self.context = self.simulation = self.recorder = None
        if stack != 'kinematics':
            self.simulation = VirtualDrives(channel, (1, 2), positions, eds, absolute_encoder)
            self.drives = self.simulation.drives
            self._recorder_bus, self.recorder, self._notifier = open_recorder(channel)
        try:
            if stack == 'master':
                self._start_master(master or {}, axes, home_on_start, before_start)
            else:
                base = {} if stack == 'kinematics' else (
                    FAST_NODES if fast_supervision else FAST_MOTION)
                if stack == 'system':
                    base = dict(base, **SYSTEM_STACK,
                                **(SYSTEM_SUPERVISION if fast_supervision else {}))
                self._start_ros(stack, dict(base, **(parameters or {})), eds)
        except Exception:
            self.close()
            raise

    # -- set-up ---------------------------------------------------------------------------

    def _start_master(self, master, axes, home_on_start, before_start):
        # The master alone is stepped only while a test waits (until()): what a test does in
        # between (sending a burst of frames) is no stalled cycle, so ours allows a second.
        self.config = MasterConfig(axes=axes or slide_axes(), can_channel=self.channel,
                                   **dict(FAST_MASTER, cycle_stall_timeout=1.0, **master))
        self._master_bus = can.Bus(interface='virtual', channel=self.channel)
        self.master = SlideMaster(self.config, bus=self._master_bus,
                                  home_on_start=home_on_start)
        if before_start:
            before_start(self)
        self.master.start()

    def _start_ros(self, stack, parameters, eds):
        import rclpy
        from crossstrip_ros.interpreter import freeze_garbage
        from crossstrip_ros.nodes.process import Spinner
        from rclpy.parameter import Parameter

        self.context = rclpy.Context()
        rclpy.init(context=self.context)
        if not isinstance(eds, str):
            parameters = dict(parameters, eds_files=list(eds))
        elif eds != DEFAULT_EDS:
            parameters = dict(parameters, eds_files=[eds, eds])
        overrides = [Parameter(k, value=v) for k, v in parameters.items()]
        if stack == 'kinematics':
            from crossstrip_ros.nodes.kinematics_node import KinematicsNode
            self.node = KinematicsNode(context=self.context, parameter_overrides=[
                Parameter(k, value=v) for k, v in (parameters or {}).items()])
            nodes = [self.node]
        elif stack == 'driver':
            from crossstrip_ros.nodes.driver_node import DriverNode
            overrides += [Parameter('can_interface', value='virtual'),
                          Parameter('can_channel', value=self.channel)]
            self.node = DriverNode(context=self.context, parameter_overrides=overrides)
            nodes = [self.node]
        else:
            from crossstrip_ros.demo.testbed import Testbed
            self.testbed = Testbed(simulation=self.simulation, context=self.context,
                                   with_tracker=self.with_tracker,
                                   parameter_overrides=overrides)
            self.node = self.testbed.driver
            nodes = self.testbed.nodes
        self.client = Client(self.context)
        # As `ros2 run` spins them: the driver on threads of its own, the rest on this one.
        self.executor = Spinner(nodes + [self.client.node], self.context)
        freeze_garbage()

    @property
    def master(self):
        """Return the SlideMaster (the driver node's, from its configure on)."""
        node = getattr(self, 'node', None)
        if node is not None:
            return getattr(node, 'master', None)
        return getattr(self, '_master', None)

    @master.setter
    def master(self, master):
        self._master = master

    # -- waiting --------------------------------------------------------------------------

    def until(self, predicate, timeout=5.0):
        """Run the stack until ``predicate()`` holds or ``timeout`` s pass; return it."""
        deadline = time.monotonic() + timeout
        while True:
            if self.stack == 'master':
                self.events += self.master.step()
            else:
                self.executor.spin_once(timeout_sec=0.005)
            if predicate():
                return True
            if time.monotonic() > deadline:
                return False
            if self.stack == 'master':
                # The next thing to happen is a frame (TPDOs every 5 ms): step on its arrival.
                count = len(self.recorder.frames)
                self.recorder.wait_for(lambda: len(self.recorder.frames) > count, 0.005)

    def ready(self, timeout=10.0):
        """Wait until the driver is ready for motion (and the trajectory knows); return self."""
        assert self.until(lambda: self.master is not None
                          and self.master.state is DriverState.READY, timeout), \
            self.master.reason if self.master is not None else 'the driver never configured'
        started = getattr(self.node, '_started', None)     # a driver node's autostart
        if started is not None:
            # driver_state says ready before autostart's activate has returned: until then the
            # lifecycle is still activating (a deactivate would be refused as 'try again').
            assert self.until(started.is_set, timeout), 'autostart never finished'
        if self.testbed is not None:
            # The trajectory node takes goals once it has the driver's state and its joints.
            goals = self.testbed.trajectory.goals
            assert self.until(lambda: goals.driver_ready and goals.joints_current(
                time.monotonic()), timeout)
        return self

    def for_bus_time(self, seconds):
        """Run the stack while ``seconds`` pass on the bus (by the drives' heartbeats)."""
        beats = max(1, round(seconds / FAST_MASTER['heartbeat_period']))
        start = len(self.recorder.snapshot(0x701))
        self.until(lambda: len(self.recorder.snapshot(0x701)) >= start + beats,
                   timeout=10 * seconds + 1.0)

    # -- the drives -----------------------------------------------------------------------

    def inject(self, index, action):
        """Call ``action(drive, now)`` on one simulated drive, apart from its thread."""
        with self.simulation.locked():
            action(self.drives[index], self.simulation.now())

    def set_fault(self, index, name, value=True):
        """Set one of a drive's fault switches (e.g. 'silent_heartbeat')."""
        self.inject(index, lambda drive, now: setattr(drive.faults, name, value))

    def close(self):
        """Stop everything the rig started, last first (each step even if one fails)."""
        import contextlib

        with contextlib.ExitStack() as steps:       # callbacks run last-registered first
            if self.simulation is not None:
                steps.callback(self.simulation.close)
                steps.callback(close_recorder, self._recorder_bus, self._notifier)
            if getattr(self, '_master_bus', None) is not None:
                steps.callback(self._master_bus.shutdown)
            if self.context is not None:
                import rclpy
                steps.callback(rclpy.try_shutdown, context=self.context)
            if self.client is not None:
                steps.callback(self.client.node.destroy_node)
            if self.testbed is not None:
                for node in self.testbed.nodes:
                    steps.callback(node.destroy_node)
                steps.callback(self.testbed.close)
            elif self.node is not None:
                steps.callback(self.node.destroy_node)
                steps.callback(self.node.close)
            elif self.master is not None and self.master.state is not DriverState.STOPPED:
                steps.callback(self.master.shutdown)
            if self.executor is not None:
                steps.callback(self.executor.shutdown)      # first: no callback runs after


class Client:
    """
    A user's node: goals in; goal_status, shapes, joint states and diagnostics recorded.

    ``statuses`` keeps every goal_status; the streams (paths, tips, markers, joint states,
    diagnostics) keep their latest messages.
    """

    def __init__(self, context, name='user_stack', namespace=''):
        import rclpy
        from crossstrip_ros.nodes import qos
        from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
        from geometry_msgs.msg import PointStamped, PoseStamped
        from nav_msgs.msg import Path
        from sensor_msgs.msg import JointState
        from trajectory_msgs.msg import JointTrajectory
        from visualization_msgs.msg import MarkerArray

        self.node = rclpy.create_node(name, context=context, namespace=namespace)
        self.statuses = []
        # The streams keep their latest messages only (a soak must not grow without bound).
        self.paths, self.tips, self.markers = (deque(maxlen=100) for _ in range(3))
        self.joint_states, self.diagnostics = deque(maxlen=2000), deque(maxlen=500)
        node = self.node
        node.create_subscription(DiagnosticStatus, 'goal_status', self.statuses.append,
                                 qos.GOAL_STATUS)
        node.create_subscription(Path, 'backbone', self._keep(self.paths), qos.LATCHED)
        node.create_subscription(PoseStamped, 'tip_pose', self._keep(self.tips), qos.LATCHED)
        node.create_subscription(MarkerArray, 'backbone_markers', self._keep(self.markers),
                                 qos.LATCHED)
        self.joint_state_count = 0          # every joint state that came (the deque keeps 2000)
        node.create_subscription(JointState, 'joint_states', self._on_joint_state,
                                 qos.JOINT_STATES)
        self.driver_states = deque(maxlen=100)
        node.create_subscription(DiagnosticStatus, 'driver_state', self._keep(self.driver_states),
                                 qos.DRIVER_STATE)
        node.create_subscription(DiagnosticArray, 'diagnostics', self._keep(self.diagnostics),
                                 qos.DIAGNOSTICS)
        self.goals = node.create_publisher(PointStamped, 'tip_goal', qos.COMMANDS)
        self.joint_command = node.create_publisher(JointState, 'joint_command', qos.COMMANDS)
        self.joint_trajectory = node.create_publisher(JointTrajectory, 'joint_trajectory',
                                                      qos.COMMANDS)
        self._next_id = 1
        self._clients = {}

    def _on_joint_state(self, msg):
        self.joint_states.append(msg)
        self.joint_state_count += 1

    def joint_states_since(self, mark):
        """Return the joint states that came since ``joint_state_count`` was ``mark``."""
        new = self.joint_state_count - mark
        return list(self.joint_states)[-new:] if new > 0 else []

    @staticmethod
    def _keep(store):
        def keep(msg):      # rclpy needs a callback with a signature (deque.append has none)
            store.append(msg)
        return keep

    def send_goal(self, x, z, y=0.0, frame='crossstrip_base', stamp=None):
        """Publish a tip goal stamped (sec, 0) with a counter; return its goal id."""
        from geometry_msgs.msg import PointStamped

        goal = PointStamped()
        goal.header.stamp.sec = self._next_id if stamp is None else stamp
        goal.header.frame_id = frame
        goal.point.x, goal.point.y, goal.point.z = float(x), float(y), float(z)
        self.goals.publish(goal)
        self._next_id += 1
        return f'{goal.header.stamp.sec}.000000000'

    def send_joints(self, names, positions):
        """Publish a joint_command."""
        from sensor_msgs.msg import JointState

        self.joint_command.publish(JointState(name=list(names),
                                              position=[float(p) for p in positions]))

    def publish_joint_state(self, names, positions, sec=1, nanosec=0):
        """Publish a joint state as a driver would (stamped (sec, nanosec))."""
        from crossstrip_ros.nodes import qos
        from sensor_msgs.msg import JointState

        if not hasattr(self, '_joint_states_out'):
            self._joint_states_out = self.node.create_publisher(JointState, 'joint_states',
                                                                qos.JOINT_STATES)
        msg = JointState(name=list(names), position=[float(p) for p in positions])
        msg.header.stamp.sec, msg.header.stamp.nanosec = sec, nanosec
        self._joint_states_out.publish(msg)
        return self._joint_states_out

    @property
    def driver_ready(self):
        """Return True if the latest driver_state says ready."""
        return bool(self.driver_states) and self.driver_states[-1].message == 'ready'

    def bus_status(self):
        """Return the values of the driver's bus status in the latest diagnostics, or {}."""
        for array in reversed(self.diagnostics):
            for status in array.status:
                if status.name == 'crossstrip_driver: bus':
                    return values(status)
        return {}

    def history(self, goal_id):
        """Return the goal_status messages of one goal, in order."""
        return [s for s in self.statuses if s.hardware_id == goal_id]

    def states(self, goal_id):
        """Return the states of one goal, in order."""
        return [s.message for s in self.history(goal_id)]

    def terminal(self, goal_id):
        """Return the terminal goal_status of a goal, or None."""
        ends = [s for s in self.history(goal_id) if s.message in TERMINAL]
        return ends[0] if ends else None

    def service(self, service_type, name):
        """Return a client of the named service, made on the first call."""
        if name not in self._clients:
            self._clients[name] = self.node.create_client(service_type, name)
        return self._clients[name]


def call(rig, service_type, name, request, timeout=10.0):
    """Return the response of a service called through the rig's client (the rig spinning)."""
    client = rig.client.service(service_type, name)
    assert rig.until(client.service_is_ready, timeout), f'service {name} not available'
    future = client.call_async(request)
    assert rig.until(future.done, timeout), f'service {name} did not answer'
    return future.result()


def wait_terminal(rig, goal_id, timeout=15.0):
    """Spin until the goal has ended; return its terminal goal_status."""
    assert rig.until(lambda: rig.client.terminal(goal_id) is not None, timeout), \
        rig.client.states(goal_id)
    return rig.client.terminal(goal_id)
