"""
``ros2 run crossstrip_ros driver``: node ``crossstrip_driver``, the two slides over CAN.

A thin shell around :class:`crossstrip_ros.driver.SlideMaster`: parameters in, joint states,
diagnostics and the driver's state out, commands and services passed on. The control cycle (the
master's step, joint states, driver_state, diagnostics) runs on a thread of its own, outside the
executor, so nothing a client asks for can delay it; our heartbeat is withheld when it stops.
A service waits for what it started (``recover`` answers when the drives are ready for
motion) on an Answer the cycle gives; beyond ``MAX_WAITING_CALLS`` at once calls are refused as
busy, and the executor has threads for the waiting ones, halt and the transitions besides
(``EXECUTOR_THREADS``); ``halt`` never waits behind anything. Every call into the master holds
one lock, briefly. (rclpy 7.1.6's coroutines would hold no thread, but lose resumptions of a
future set from another thread: ros2/rclpy#1467.)

A lifecycle node: configure opens the bus, boots and configures the drives (they stay
disabled); activate enables them and homes when due; deactivate quick-stops and disables;
cleanup leaves the drives pre-operational and closes the bus. With ``autostart`` (the default)
it configures and activates itself once spun, so ``ros2 run`` gives a driver ready for motion.
"""

import sys
import threading
import time
import traceback

from crossstrip_ros.canbus import BusError
from crossstrip_ros.cia402.statemachine import State
from crossstrip_ros.driver import AxisConfig, MasterConfig, SlideMaster
from crossstrip_ros.driver.commands import parse_joint_command, parse_trajectory, \
    segment_speed_violation, TrajectoryPlayer
from crossstrip_ros.driver.cycle import CycleThread
from crossstrip_ros.driver.master import profile_errors
from crossstrip_ros.driver.session import default_path, SessionRecord
from crossstrip_ros.driver.state import DriverState
from crossstrip_ros.nodes import qos
from crossstrip_ros.nodes.discovery import announce_often
from crossstrip_ros.nodes.lifecycle import run, StartupError
from crossstrip_ros.nodes.logs import after_shutdown, BACKGROUND
from crossstrip_ros.nodes.parameters import accepted, declare_all, ParameterSpec, proposed, \
    refused, settable
from crossstrip_ros.nodes.transitions import guard_change_state, reported
from crossstrip_ros.resources import shared_file
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.callback_groups import MutuallyExclusiveCallbackGroup, ReentrantCallbackGroup
from rclpy.lifecycle import LifecycleNode, TransitionCallbackReturn
from sensor_msgs.msg import JointState
from std_srvs.srv import SetBool, Trigger
from trajectory_msgs.msg import JointTrajectory

NAME = 'driver'
SUMMARY = ('Runs node crossstrip_driver: boots, configures, enables and homes the two CiA 402 '
           'slide drives (q1: strip insertion, q2: crossover disc) over CANopen, publishes their '
           'joint states and its own state, executes joint commands and trajectories within '
           'the joint limits, and quick-stops both axes on any fault.')
TOPICS = (
    'publishes  joint_states (sensor_msgs/JointState): measured positions (m), velocities (m/s)',
    'publishes  driver_state (diagnostic_msgs/DiagnosticStatus, latched, liveliness): starting,',
    '           homing, ready, halted, fault or stopped, the reason, each joint homed or not',
    'publishes  diagnostics (diagnostic_msgs/DiagnosticArray): per-axis drive state and faults',
    'subscribes joint_command (sensor_msgs/JointState): position set-points by joint name',
    'subscribes joint_trajectory (trajectory_msgs/JointTrajectory): timed set-points',
    'service    ~/enable (std_srvs/SetBool), ~/home, ~/halt, ~/recover (std_srvs/Trigger):',
    '           each answers when done (ready for motion), or with the reason it failed',
    'service    ~/change_state, ~/get_state, ... (lifecycle_msgs): a managed (lifecycle) node',
)
PARAMETERS = (
    ParameterSpec('can_interface', 'virtual', 'python-can interface (virtual, socketcan, pcan, '
                  'remote, ...)'),
    ParameterSpec('can_channel', 'crossstrip', 'python-can channel (e.g. can0, vcan0)'),
    ParameterSpec('can_bitrate', 1000000, 'CAN bit rate (bit/s)', 10000, 1000000),
    ParameterSpec('joint_names', ['q1', 'q2'], 'joint names, in axis order'),
    ParameterSpec('node_ids', [1, 2], 'CANopen node id of each axis'),
    ParameterSpec('eds_files', ['', ''], "object dictionary (EDS/DCF) of each axis's drive; "
                  "'' = the shipped config/slide_drive.eds"),
    ParameterSpec('counts_per_meter', [1.0e6, 1.0e6], 'position counts per metre of each axis'),
    ParameterSpec('offsets', [0.0, 0.035], 'joint value (m) at zero counts of each axis'),
    ParameterSpec('q1_limits', [-0.004, 0.004], 'limits of the first joint (m)'),
    ParameterSpec('q2_limits', [0.020, 0.050], 'limits of the second joint (m)'),
    settable('profile_velocity', [0.01, 0.01], 'profile velocity of each axis (m/s)'),
    settable('profile_acceleration', [0.1, 0.1], 'profile acceleration of each axis '
             '(m/s^2)'),
    settable('profile_deceleration', [0.1, 0.1], 'profile deceleration of each axis '
             '(m/s^2): cancel, abort and an empty joint_trajectory brake on it'),
    ParameterSpec('quick_stop_deceleration', [0.5, 0.5], 'quick stop deceleration (0x6085) of '
                  'each axis (m/s^2): halt, faults, disable and shutdown brake on it'),
    ParameterSpec('home_on_start', True, 'home both axes once they are enabled at start'),
    ParameterSpec('homing_method', 35, 'CiA 402 homing method (0x6098) of both axes; 0: none '
                  '(absolute encoders)', -128, 127),
    ParameterSpec('homing_speed', 0.002, 'homing speed, search for the switch (m/s)', 1e-6, 1.0),
    ParameterSpec('homing_acceleration', 0.05, 'homing acceleration (m/s^2)', 1e-6, 100.0),
    ParameterSpec('homing_timeout', 30.0, 'time allowed for homing (s)', 0.1, 600.0),
    ParameterSpec('master_node_id', 127, 'node id of our heartbeat', 1, 127),
    ParameterSpec('heartbeat_period', 0.02, 'heartbeat period of the master and the drives (s)',
                  0.001, 10.0),
    ParameterSpec('heartbeat_timeout', 0.2, 'a drive silent this long by the bus is lost (s)',
                  0.002, 60.0),
    ParameterSpec('consumer_timeout', 0.4, 'the drives fault if our heartbeat stops this long '
                  '(s)', 0.002, 60.0),
    ParameterSpec('feedback_period', 0.005, 'TPDO period (s): event timer, or SYNC period with '
                  'feedback_sync', 0.001, 1.0),
    ParameterSpec('feedback_sync', False, 'drive the TPDOs by SYNC instead of event timers'),
    ParameterSpec('stale_timeout', 0.1, 'feedback older than this by the bus is stale (s)',
                  0.002, 10.0),
    ParameterSpec('boot_timeout', 2.0, 'wait for a boot-up message (s)', 0.01, 60.0),
    ParameterSpec('boot_retries', 2, 'NMT resets to try more before giving up', 0, 100),
    ParameterSpec('sdo_timeout', 1.0, 'SDO answer timeout (s)', 0.001, 10.0),
    ParameterSpec('service_timeout', 60.0, 'enable, home and recover answer within this (s)',
                  0.1, 3600.0),
    ParameterSpec('session_file', '', 'record of how the driver last stopped; '
                  "'' = $ROS_HOME/crossstrip_ros/<node>@<interface>-<channel>.session.yaml"),
    ParameterSpec('autostart', True, 'configure and activate at start (false: wait for the '
                  'lifecycle transitions)'),
    settable('state_rate', 100.0, 'joint_states rate and control cycle (Hz)', 1.0, 2000.0),
    settable('diagnostics_rate', 1.0, 'diagnostics rate (Hz); also sent on every change',
             0.01, 100.0),
)
_PROFILE = ('profile_velocity', 'profile_acceleration', 'profile_deceleration')
MAX_WAITING_CALLS = 4     # enable, home and recover calls waiting at once; more are busy
MAX_WAITING_HALTS = 2     # halt calls waiting for standstill at once; more answer at once
STATE_REPUBLISH = 0.25    # s: driver_state again, unchanged, for subscribers that matched late
_LEVELS = {DriverState.READY: DiagnosticStatus.OK, DriverState.STARTING: DiagnosticStatus.WARN,
           DriverState.HOMING: DiagnosticStatus.WARN, DriverState.HALTED: DiagnosticStatus.WARN,
           DriverState.FAULT: DiagnosticStatus.ERROR, DriverState.STOPPED: DiagnosticStatus.STALE}


def master_config(values):
    """Build the MasterConfig from the parameter values; raise ValueError naming a parameter."""
    joints = list(values['joint_names'])
    if len(joints) != 2 or len(set(joints)) != 2 or not all(joints):
        raise ValueError(f'parameter joint_names must name two different joints, got {joints}')
    for name in ('node_ids', 'eds_files', 'counts_per_meter', 'offsets', 'profile_velocity',
                 'profile_acceleration', 'profile_deceleration', 'quick_stop_deceleration'):
        if len(values[name]) != 2:
            raise ValueError(f'parameter {name} needs one value per joint (2), got '
                             f'{list(values[name])}')
    for name in ('q1_limits', 'q2_limits'):
        if len(values[name]) != 2:
            raise ValueError(f'parameter {name} must be [lower, upper], got {list(values[name])}')
    axes = []
    for i, joint in enumerate(joints):
        try:
            axes.append(AxisConfig(
                joint=joint, node_id=int(values['node_ids'][i]),
                eds=values['eds_files'][i] or shared_file('config/slide_drive.eds'),
                counts_per_meter=float(values['counts_per_meter'][i]),
                offset=float(values['offsets'][i]),
                limits=tuple(float(v) for v in values[('q1_limits', 'q2_limits')[i]]),
                velocity=float(values['profile_velocity'][i]),
                acceleration=float(values['profile_acceleration'][i]),
                deceleration=float(values['profile_deceleration'][i]),
                quick_stop_deceleration=float(values['quick_stop_deceleration'][i]),
                homing_method=values['homing_method'], homing_speed=values['homing_speed'],
                homing_zero_speed=values['homing_speed'] / 4.0,
                homing_acceleration=values['homing_acceleration']))
        except ValueError as error:
            raise ValueError(f'parameters of joint {joint}: {error}') from None
    names = ('can_interface', 'can_channel', 'can_bitrate', 'master_node_id',
             'heartbeat_period', 'heartbeat_timeout', 'consumer_timeout', 'feedback_period',
             'feedback_sync', 'stale_timeout', 'boot_timeout', 'boot_retries', 'sdo_timeout',
             'homing_timeout')
    return MasterConfig(axes=tuple(axes), cycle_stall_timeout=cycle_stall_timeout(values),
                        **{name: values[name] for name in names})


def cycle_stall_timeout(values):
    """
    Return how long the control cycle may not run before our heartbeat is withheld (s).

    Five cycle periods (two heartbeat periods at the least): a stall that long withholds a
    frame or two, which the drives' consumers allow; one that lasts their consumer time more
    faults them, as a dead process would.
    """
    return max(5.0 / values['state_rate'], 2.0 * values['heartbeat_period'])


class Answer:
    """A service call's (success, message), given by the control cycle, awaited by the call."""

    def __init__(self):
        self._given = threading.Event()
        self._result = None

    def give(self, result):
        """Set the answer (the first one counts)."""
        if not self._given.is_set():
            self._result = result
            self._given.set()

    def wait(self):
        """Wait for the answer (the cycle always gives one: at the latest at its deadline)."""
        self._given.wait()
        return self._result


def _listed(verbs):
    """Return 'recover', 'recover and home', 'home, recover and home'."""
    return verbs[0] if len(verbs) == 1 else ', '.join(verbs[:-1]) + ' and ' + verbs[-1]


def _seconds(stamp):
    return stamp.sec + stamp.nanosec * 1e-9


class DriverNode(LifecycleNode):
    """Node crossstrip_driver."""

    NEEDS_THREADS = True      # its transitions wait for the drives (see lifecycle.Spinner)
    # Waiting calls hold an executor thread each, bounded: the waiting enable/home/recover and
    # halt calls, a transition, autostart, and one for everything else (parameters, commands).
    EXECUTOR_THREADS = MAX_WAITING_CALLS + MAX_WAITING_HALTS + 3

    def __init__(self, bus=None, **node_kwargs):
        super().__init__('crossstrip_driver', **node_kwargs)
        self.values = declare_all(self, PARAMETERS)
        master_config(self.values)              # bad parameters stop the node here, not later
        self._bus = bus
        self.master = None                      # from configure to cleanup
        self.session = None
        self._active = False
        self._not_configured = 'unconfigured (lifecycle): configure the node'
        self._setup_error = ''                  # why the last configure could not open the bus
        self._autostarting = False
        self.transition_error = 'a transition failed'    # what the last one raised
        self.finished = False                   # lifecycle shutdown: the process may end
        self._lock = threading.Lock()
        self._stepped = threading.Condition(self._lock)    # notified after every step
        self._trajectory = None
        self._published_state = None
        self._asserted = -float('inf')
        self._state_sent = -float('inf')
        self._diagnosed = -float('inf')
        self._emcys_shown = ()
        self._rejections = 0
        self._last_rejection = ''
        self._waiters = []                      # (done, deadline, verb, timeout, Answer)
        self._calls = []                        # the verbs of the service calls waiting
        self._halts_waiting = 0
        self._halt_at_start = False             # halt came while autostart was configuring
        self._halts = 0                         # halts done (one during activate is no failure)
        self.failure = None                     # what ends the process (raised by the Spinner)
        services = ReentrantCallbackGroup()
        self.joint_states = self.create_publisher(JointState, 'joint_states', qos.JOINT_STATES)
        self.driver_state = self.create_publisher(DiagnosticStatus, 'driver_state',
                                                  qos.DRIVER_STATE)
        self.diagnostics = self.create_publisher(DiagnosticArray, 'diagnostics',
                                                 qos.DIAGNOSTICS)
        self.create_subscription(JointState, 'joint_command', self._on_joint_command,
                                 qos.COMMANDS)
        self.create_subscription(JointTrajectory, 'joint_trajectory', self._on_trajectory,
                                 qos.COMMANDS)
        self.create_service(SetBool, '~/enable', self._on_enable, callback_group=services)
        self.create_service(Trigger, '~/home', self._service(self._home, 'home'),
                            callback_group=services)
        self.create_service(Trigger, '~/halt', self._on_halt, callback_group=services)
        self.create_service(Trigger, '~/recover',
                            self._service(lambda: self.master.recover(), 'recover'),
                            callback_group=services)
        self.add_on_set_parameters_callback(self._on_set_parameters)
        # The transitions wait on the control cycle: run them once the node is spun.
        self._autostart = self.create_timer(
            0.0, self._on_autostart, callback_group=MutuallyExclusiveCallbackGroup()) \
            if self.values['autostart'] else None
        # Until autostart has configured and activated (or failed), services wait for it:
        # a client that sees the driver come up must not be told it is inactive.
        self._started = threading.Event()
        if self._autostart is None:
            self._started.set()
        guard_change_state(self, self._transition_busy)
        self._cycle = CycleThread(self._on_cycle, 1.0 / self.values['state_rate'],
                                  name=f'{self.get_name()}-cycle').start()

    def _transition_busy(self):
        """Return why a ChangeState request must wait ('' if it need not): autostart runs."""
        if not self._started.is_set():
            return 'autostart is configuring and activating the node; try again when it is done'
        return ''

    @property
    def _joints(self):
        return list(self.values['joint_names'])

    # -- lifecycle ----------------------------------------------------------------------------

    def _on_autostart(self):
        if self._autostart.is_canceled():
            return
        self._autostart.cancel()
        try:
            self._autostarting = True
            configured = self.trigger_configure()
            self._autostarting = False
            if configured is not TransitionCallbackReturn.SUCCESS:
                if self._setup_error:
                    # As a bad parameter: the interface or the dictionaries do not fit; stop
                    # (the Spinner raises it in the main thread).
                    self.failure = StartupError(self._setup_error)
                return
            self.trigger_activate()
        finally:
            self._started.set()

    @reported
    def on_configure(self, state):
        """Open the bus, boot and configure the drives; answer once they are (disabled)."""
        config = master_config(self.values)
        self._setup_error = ''
        try:
            self.session = SessionRecord(self.values['session_file'] or default_path(
                self.get_fully_qualified_name(), config.can_interface, config.can_channel))
            unclean = self.session.unclean_stop()
            master = SlideMaster(config, bus=self._bus,
                                 home_on_start=self.values['home_on_start'],
                                 unclean_stop=unclean, enable_after_boot=False)
            # Written before the drives start: a record that cannot be written stops here,
            # before any drive is touched, and a stop during the boot counts as unclean.
            try:
                self.session.mark_running()
            except OSError:
                master.shutdown()            # closes the bus it opened
                raise
        except (BusError, ValueError, OSError) as error:
            self._setup_error = str(error)
            # Starting by itself, the node stops with this error (one line, see run()).
            return self._failed('configure', self._setup_error, log=not self._autostarting)
        with self._stepped:
            self.master = master
            master.start()
        self._log(
            'info', f'booting drives {list(self.values["node_ids"])} on {config.can_interface}:'
            f'{config.can_channel}; joint limits q1 {list(self.values["q1_limits"])}, '
            f'q2 {list(self.values["q2_limits"])} m; homing method '
            f'{self.values["homing_method"]}'
            + (f'; {unclean}: not homing by itself' if unclean else ''))
        with self._stepped:
            ok, message = self._wait(self._configured, self.values['service_timeout'])
        if not ok:
            self._close_master()
            return self._failed('configure', message)
        return TransitionCallbackReturn.SUCCESS

    @reported
    def on_activate(self, state):
        """
        Enable the drives (and home them when due); answer once ready for motion.

        Drives in fault stay so, as at any other time, until ``recover``: the node is active
        and says so on driver_state (a fault is never reset without being asked).
        """
        with self._stepped:
            if self._halt_at_start and not self._started.is_set():
                return self._failed('activate', 'halt was called while autostart configured '
                                    'the drives; activate the node to enable them')
            self._active = True
            self.master.enable_after_boot = True     # a recover's reboot enables again
            if self.master.state is DriverState.FAULT:
                ok, message = True, f'activate: {self.master.reason}'
            else:
                halts = self._halts
                accepted, message = self.master.enable(True)
                ok, message = self._wait(lambda: self._activated(halts), self.values[
                    'service_timeout']) if accepted else (False, message)
            if not ok:
                self._active = False
                self.master.enable_after_boot = False
                self.master.enable(False)
        if not ok:
            return self._failed('activate', message)
        self._log('info' if message.startswith('activate: ready') else 'warning', message)
        return TransitionCallbackReturn.SUCCESS

    def _activated(self, halts):
        if self.master.state is DriverState.FAULT or (
                self.master.state is DriverState.HALTED and self._halts != halts):
            # A fault, or a halt called while activating: active, and driver_state says why.
            return True, f'activate: {self.master.reason}'
        return self._ready_for_motion('activate', not_homed_ok=True)

    @reported
    def on_deactivate(self, state):
        """Quick-stop, then disable the drives at standstill."""
        with self._stepped:
            self._active = False
            self._trajectory = None
            self.master.enable_after_boot = False
            accepted, message = self.master.enable(False)
            result = self._wait(lambda: self._disabled('deactivate'),
                                self.values['service_timeout']) if accepted else \
                (False, message)
        if not result[0]:
            return self._failed('deactivate', result[1])
        self._log('info', f'deactivated: {result[1]}')
        return TransitionCallbackReturn.SUCCESS

    @reported
    def on_cleanup(self, state):
        """Leave the drives pre-operational and close the bus."""
        self._active = False
        self._close_master()
        self._not_configured = 'unconfigured (lifecycle): configure the node'
        return TransitionCallbackReturn.SUCCESS

    @reported
    def on_shutdown(self, state):
        """Stop as at Ctrl-C (quick stop, disable, pre-operational, bus closed), then end."""
        self._active = False
        self._close_master()
        self.finished = True          # the process ends once this transition has answered
        return TransitionCallbackReturn.SUCCESS

    def on_error(self, state):
        """Stop the drives and start over unconfigured (a transition raised)."""
        self._active = False
        self._close_master()
        self._not_configured = (f'unconfigured (lifecycle): {self.transition_error}; the '
                                f'drives were stopped')
        return TransitionCallbackReturn.SUCCESS

    def destroy_node(self):
        """Stop the control cycle; destroy the node and its lifecycle state machine."""
        self._cycle.stop()
        self.release_waiting()
        super().destroy_node()
        # rclpy's LifecycleNode leaves its state machine alive, and with it the rcl node and
        # the context's DDS participant, until the garbage collector frees it -- which after
        # gc.freeze() it never does. Leaked participants take the low participant ids that
        # localhost-only discovery probes, and later processes stop finding each other.
        self._state_machine.destroy_when_not_in_use()

    def _failed(self, transition, reason, log=True):
        if log:
            self._log('error', f'{transition} failed: {reason}')
        if self.master is None:
            self._not_configured = f'unconfigured (lifecycle): configure failed: {reason}'
        return TransitionCallbackReturn.FAILURE

    def _configured(self):
        # Booted and configured: every drive started. A drive that reports a fault after its
        # boot is configured all the same (recover resets it); one that never booted is not.
        state, axes = self.master.state, self.master.axes
        if state is DriverState.STARTING or any(a.busy for a in axes):
            return None
        if state is DriverState.FAULT and not all(a.operational for a in axes):
            return False, self.master.reason
        return True, 'configured'

    def _close_master(self):
        """Stop the drives and close the bus (any state); record a clean stop."""
        self.close()
        with self._stepped:
            self.master = None
            self._trajectory = None

    def _refusal(self):
        """Return why motion is refused by the node's lifecycle state, or '' when active."""
        if self.master is None:
            return self._not_configured
        if not self._active:
            return 'inactive (lifecycle): activate the node to enable the drives'
        return ''

    def _on_set_parameters(self, parameters):
        """Check run-time changes by the start-up rules; write a new profile to the drives."""
        values = proposed(self.values, parameters)
        try:
            config = master_config(values)
        except ValueError as error:
            return refused(error)
        if self.master is not None and any(p.name in _PROFILE for p in parameters):
            error = self._write_profile(config, master_config(self.values))
            if error:
                return refused(error)
        self._cycle.period = 1.0 / values['state_rate']
        with self._lock:
            if self.master is not None:
                self.master.cycle_stall_timeout = config.cycle_stall_timeout
        self.values = values
        return accepted(self.get_logger(), parameters)

    def _write_profile(self, config, old):
        """
        Write a new profile to both drives; return why it failed ('' when both hold it).

        All or nothing: when one drive's writes fail, the other is written back to the old
        profile, and the parameters stay as they were.
        """
        timeout = 2.0 * config.sdo_timeout * len(_PROFILE)
        with self._lock:
            try:
                writes = self.master.set_profile(config.axes)
            except ValueError as error:
                return f'profile not changed: {error}'
        errors = profile_errors(writes, timeout=timeout)
        if not errors:
            return ''
        again = {}
        with self._lock:
            back = []
            for axis, before in zip(self.master.axes, old.axes):
                if axis.config.joint not in errors and axis.config != before:
                    try:
                        back.append((axis.config.joint, axis.set_profile(before)))
                    except ValueError as error:
                        again[axis.config.joint] = str(error)
        again.update(profile_errors(back, timeout=timeout))
        said = '; '.join(f'{joint}: {error}' for joint, error in errors.items())
        undone = '; '.join(f'{joint}: {error}' for joint, error in again.items())
        return (f'writing the profile to the drives failed: {said}; the old profile is kept'
                + (f' (writing it back failed: {undone})' if undone else ''))

    # -- commands -------------------------------------------------------------------------

    def _reject(self, what, reason):
        """Log a rejected command and show it on diagnostics at once (with the count)."""
        self._rejections += 1
        self._last_rejection = f'{what} rejected: {reason}'
        self._log('warning', self._last_rejection)
        self._publish_diagnostics()

    def _on_joint_command(self, msg):
        with self._lock:
            try:
                positions = parse_joint_command(msg.name, msg.position, self._joints)
            except ValueError as error:
                self._reject('joint_command', error)
                return
            if self._refusal():
                self._reject('joint_command', f'motion refused: {self._refusal()}')
                return
            self._trajectory = None
            accepted, reason = self.master.move(positions)
            if not accepted:
                self._reject('joint_command', reason)

    def _on_trajectory(self, msg):
        if not msg.points:
            self._stop_motion()
            return
        points = [(point.positions, _seconds(point.time_from_start)) for point in msg.points]
        with self._lock:
            try:
                plan = parse_trajectory(msg.joint_names, points, self._joints)
                if self._refusal():
                    self._reject('joint_trajectory', f'motion refused: {self._refusal()}')
                    return
                for _, target in plan:
                    reason = self.master.check(target)
                    if reason:
                        raise ValueError(reason)
            except ValueError as error:
                self._reject('joint_trajectory', error)
                return
            if self.master.state is not DriverState.READY:
                self._reject('joint_trajectory', f'motion refused: {self.master.reason}')
                return
            start = dict(zip(self.master.joints,
                             (axis.position for axis in self.master.feedback())))
            velocities = dict(zip(self.master.joints, self.values['profile_velocity']))
            reason = segment_speed_violation(plan, start, velocities)
            if reason:
                self._reject('joint_trajectory', reason)
                return
            start_time = time.monotonic()
            stamp = _seconds(msg.header.stamp)
            if stamp > 0.0:
                start_time += stamp - self.get_clock().now().nanoseconds * 1e-9
            decelerations = dict(zip(self.master.joints, self.values['profile_deceleration']))
            self._trajectory = TrajectoryPlayer(plan, start_time, start,
                                                lead=self._trajectory_lead(),
                                                decelerations=decelerations)

    def _trajectory_lead(self):
        # A set-point goes out in the next control cycle, the drive moves on it from its next
        # profile step, and the position it reports is a TPDO period old: lead the trajectory
        # by a cycle and two feedback periods (measured: the lag was 20 ms at 100 Hz, 5 ms).
        return 1.0 / self.values['state_rate'] + 2.0 * self.values['feedback_period']

    def _stop_motion(self):
        """
        Stop what moves the slides (a trajectory or joint commands): an empty trajectory.

        As joint_trajectory_controller does on cancel: they brake on the profile deceleration
        and hold where they stop. Nothing to stop (not ready) is no error.
        """
        with self._lock:
            self._trajectory = None
            if self.master is None or self.master.state is not DriverState.READY:
                return
            accepted, message = self.master.stop_motion()
        if accepted:
            self._log('info', f'joint_trajectory empty: {message}')
        else:
            self._reject('joint_trajectory', f'stop failed: {message}')

    # -- services: each answers when what it started is over --------------------------------

    def _wait(self, done, timeout):
        """Wait (lock held) until ``done()`` returns (success, message) or the time is up."""
        deadline = time.monotonic() + timeout
        while True:
            result = done()
            if result is not None:
                return result
            remaining = deadline - time.monotonic()
            if remaining <= 0.0:
                return False, (f'not done within service_timeout {timeout} s: '
                               f'{self.master.reason}')
            self._stepped.wait(min(remaining, 0.5))

    def _ready_for_motion(self, verb, not_homed_ok=False):
        state = self.master.state
        if state is DriverState.READY:
            return True, f'{verb}: ready for motion'
        if not_homed_ok and state is DriverState.HALTED and \
                self.master.reason.startswith('not homed'):
            return True, f'{verb}: {self.master.reason}'
        if state not in (DriverState.STARTING, DriverState.HOMING):
            return False, f'{verb}: {self.master.reason}'
        return None

    def _halted(self, verb):
        """Both drives quick-stopped (or already stopped: disabled, in fault)."""
        stopped = (State.QUICK_STOP_ACTIVE, State.SWITCH_ON_DISABLED, State.READY_TO_SWITCH_ON,
                   State.SWITCHED_ON, State.FAULT, State.FAULT_REACTION_ACTIVE)
        states = [axis.state for axis in self.master.axes]
        if any(state not in stopped for state in states):
            return None
        no_hold = self.master.quick_stop_no_hold
        return True, f'{verb}: {self._said(states)}' + (f'; {no_hold}' if no_hold else '')

    def _said(self, states):
        if len(set(states)) == 1:
            return f'both drives {states[0].value}'
        return ', '.join(f'{a.config.joint} {s.value}' for a, s in zip(self.master.axes, states))

    def _disabled(self, verb):
        """Both drives disabled at standstill (a drive in fault stays in fault)."""
        if self.master.stopping:
            return None
        states = [axis.state for axis in self.master.axes]
        if any(state not in (State.SWITCH_ON_DISABLED, State.FAULT) for state in states):
            return None
        return True, f'{verb}: {self._said(states)} (stopped under control, then disabled)'

    def _run_service(self, verb, command):
        """
        Start ``command`` (after autostart) and wait until what it started is over.

        The wait is on an Answer the control cycle gives, in an executor thread: at most
        MAX_WAITING_CALLS wait at once (more are refused at once as busy), and the executor
        has threads for them and for halt and the transitions besides (EXECUTOR_THREADS).
        """
        timeout = self.values['service_timeout']
        with self._lock:
            if len(self._calls) >= MAX_WAITING_CALLS:
                return False, (f'{verb}: busy: {_listed(self._calls)} waiting to be answered; '
                               f'call again once one has answered')
            self._calls.append(verb)
        try:
            if not self._started.is_set():
                self._until(verb, lambda: (True, '') if self._started.is_set() else None,
                            timeout).wait()
            with self._lock:
                refusal = self._refusal()
                if refusal:
                    return False, f'{verb}: {refusal}'
                accepted, message = command()
                if not accepted:
                    return False, message
                done = (lambda: self._disabled(verb)) if verb == 'disable' else \
                    (lambda: self._ready_for_motion(verb))
                answer = self._until_locked(verb, done, timeout)
            success, said = answer.wait()
            # What the start said beyond the verb (homing's frame shift) is in the answer too.
            note = message.split('; ', 1)[1] if '; ' in message else ''
            return success, f'{said} ({note})' if note and success else said
        finally:
            with self._lock:
                self._calls.remove(verb)

    def _serve_halt(self):
        """
        Quick-stop both axes now, whatever else runs or waits; answer at standstill.

        Never waits behind autostart or another call: while autostart configures, the drives
        are disabled (nothing to stop), and autostart then leaves them so. While
        MAX_WAITING_HALTS halts wait for standstill, one more answers at once that the quick
        stop is under way (it holds no thread).
        """
        with self._lock:
            if self.master is None:
                return False, f'halt: {self._refusal()}'
            if not self._started.is_set() and not self._active:
                self._halt_at_start = True
                return True, ('halt: nothing to stop, the drives are disabled while being '
                              'configured; autostart will not enable them')
            if self._refusal():
                return True, (f'halt: nothing to stop, the drives are disabled '
                              f'({self._refusal()})')
            self._trajectory = None
            accepted, message = self.master.halt()
            if not accepted:
                return False, message
            self._halts += 1
            if self._halts_waiting >= MAX_WAITING_HALTS:
                return True, (f'halt: quick stop commanded; {self._halts_waiting} other halt '
                              f'calls wait for standstill')
            self._halts_waiting += 1
            answer = self._until_locked('halt', lambda: self._halted('halt'),
                                        self.values['service_timeout'])
        try:
            return answer.wait()
        finally:
            with self._lock:
                self._halts_waiting -= 1

    def _home(self):
        """Home both axes; a call while homing runs waits for that homing (lock held)."""
        if self.master.state is DriverState.HOMING:
            return True, 'homing'
        return self.master.home()

    def _until(self, verb, done, timeout):
        """Return the Answer of ``done()``'s first (success, message), or of the timeout's."""
        with self._lock:
            return self._until_locked(verb, done, timeout)

    def _until_locked(self, verb, done, timeout):
        answer = Answer()
        result = done()
        if result is not None:
            answer.give(result)
        else:
            self._waiters.append((done, time.monotonic() + timeout, verb, timeout, answer))
        return answer

    def _answer_waiters(self):
        """Resolve the waiting calls whose condition now holds or whose time is up (lock held)."""
        if not self._waiters:
            return
        now = time.monotonic()
        waiting = []
        for waiter in self._waiters:
            done, deadline, verb, timeout, answer = waiter
            try:
                result = done()
            except Exception as error:   # noqa: B902 - answered, logged, never lost
                self._log('error', f'{verb}: the wait failed (a bug: please report it): '
                                   f'{traceback.format_exc().rstrip()}')
                result = False, f'{verb} failed: {type(error).__name__}: {error}'
            if result is None and now >= deadline:
                reason = self.master.reason if self.master is not None else self._refusal()
                result = False, f'not done within service_timeout {timeout} s: {reason}'
            if result is None:
                waiting.append(waiter)
            else:
                answer.give(result)
        self._waiters = waiting

    def release_waiting(self):
        """Answer every waiting call at once: the process stops (no wait for their timeouts)."""
        with self._lock:
            waiting, self._waiters = self._waiters, []
        for _, _, verb, _, answer in waiting:
            answer.give((False, f'{verb}: the driver is stopping'))

    def _on_enable(self, request, response):
        verb = 'enable' if request.data else 'disable'
        response.success, response.message = self._answer(
            verb, lambda: self._run_service(verb, lambda: self.master.enable(request.data)))
        return response

    def _on_halt(self, request, response):
        response.success, response.message = self._answer('halt', self._serve_halt)
        return response

    def _service(self, command, verb):
        def serve(request, response):
            response.success, response.message = self._answer(
                verb, lambda: self._run_service(verb, command))
            return response
        return serve

    def _answer(self, verb, call):
        """Run a service's call; log its answer; an error is an answer too, never lost."""
        try:
            success, message = call()
        except Exception as error:      # noqa: B902 - the client gets an answer, the log a trace
            self._log('error', f'{verb} failed (a bug: please report it): '
                               f'{traceback.format_exc().rstrip()}')
            success, message = False, f'{verb} failed: {type(error).__name__}: {error}'
        self._log_service(success, message)
        return success, message

    def _log_service(self, success, message):
        self._log('info' if success else 'warning', message)

    def _log(self, level, text):
        """Log a line without waiting for rclpy's logger (see logs.py): any thread may."""
        BACKGROUND.put(self.get_logger(), level, text, self.context)

    # -- the cycle ------------------------------------------------------------------------

    def _on_cycle(self):
        """One control cycle, on the cycle's thread: step, publish, answer waiting calls."""
        try:
            self._cycle_once()
        except Exception:              # noqa: B902 - quiet only once ROS has shut down
            if not self.context.ok():
                return
            raise

    def _cycle_once(self):
        with self._stepped:
            events = self.master.step() if self.master is not None else []
            # Logged before a waiting transition or call is woken: the log keeps their order.
            for level, message in events:
                if level == 'fatal':
                    # The parameters do not fit the drives: stop, as for a bad parameter.
                    self.failure = StartupError(message)
                self._log(level if level in ('error', 'warning') else
                          'error' if level == 'fatal' else 'info', message)
            if self.master is not None:
                self._play_trajectory()
                self._publish_joint_states()
            now = time.monotonic()
            self._publish_state(republish=now - self._state_sent >= STATE_REPUBLISH)
            emcys = tuple(a.last_emcy for a in self.master.axes) if self.master else ()
            if now - self._diagnosed >= 1.0 / self.values['diagnostics_rate'] or \
                    emcys != self._emcys_shown:
                self._emcys_shown = emcys           # a new EMCY is shown at once
                self._publish_diagnostics()
            if now - self._asserted >= qos.DRIVER_STATE_ASSERT:
                self._asserted = now
                self.driver_state.assert_liveliness()
            self._answer_waiters()
            self._stepped.notify_all()

    def _play_trajectory(self):
        if self._trajectory is None:
            return
        target = self._trajectory.due(time.monotonic())
        if target is not None:
            accepted, reason = self.master.move(target)
            if not accepted:
                self._reject('joint_trajectory', f'stopped: {reason}')
                self._trajectory = None
        if self._trajectory is not None and self._trajectory.done:
            self._trajectory = None

    def _publish_joint_states(self):
        feedback = self.master.feedback()
        if any(axis.position is None for axis in feedback):
            return
        msg = JointState()
        msg.header.stamp = self.get_clock().now().to_msg()
        msg.name = self.master.joints
        msg.position = [axis.position for axis in feedback]
        msg.velocity = [axis.velocity for axis in feedback]
        self.joint_states.publish(msg)

    def _state(self):
        """Return the DriverState and its reason, the node's lifecycle state counted in."""
        refusal = self._refusal()
        if self.master is None:
            if not self._started.is_set():         # autostart is about to configure
                return DriverState.STARTING, 'starting: configuring (autostart)'
            return DriverState.STOPPED, refusal
        state = self.master.state
        if refusal and state not in (DriverState.STARTING, DriverState.FAULT):
            if not self._started.is_set():         # autostart is about to activate
                return DriverState.STARTING, 'starting: activating (autostart)'
            return DriverState.HALTED, refusal
        return state, '' if state is DriverState.READY else self.master.reason

    def _state_values(self, reason):
        values = {'reason': reason}
        homed = {a.config.joint: a.homed for a in self.master.axes} if self.master else {}
        for joint in self._joints:
            values[f'{joint}_homed'] = str(homed.get(joint, False)).lower()
        return values

    def _publish_state(self, republish=False):
        """
        Publish driver_state (and diagnostics) when the state or what it says changes.

        With ``republish``, the same state again: a subscriber that matched after the last
        change hears it now, not at the DDS writer's next heartbeat (seconds with Fast DDS).
        """
        state, reason = self._state()
        values = self._state_values(reason)
        published = (state, tuple(values.items()))
        changed = published != self._published_state
        if not changed and not republish:
            return
        self._published_state = published
        self._state_sent = time.monotonic()
        self.driver_state.publish(DiagnosticStatus(
            level=_LEVELS[state], name=self.get_fully_qualified_name(), message=state.value,
            hardware_id=f"{self.values['can_interface']}:{self.values['can_channel']}",
            values=[KeyValue(key=k, value=v) for k, v in values.items()]))
        if changed:
            self._publish_diagnostics()

    def _publish_diagnostics(self):
        self._diagnosed = time.monotonic()
        msg = DiagnosticArray()
        msg.header.stamp = self.get_clock().now().to_msg()
        master = self.master
        if master is None:
            msg.status.append(DiagnosticStatus(
                level=DiagnosticStatus.STALE, name='crossstrip_driver: bus',
                message=self._refusal(),
                hardware_id=f"{self.values['can_interface']}:{self.values['can_channel']}",
                values=[KeyValue(key='bus_state', value='closed'),
                        KeyValue(key='rejected_commands', value=str(self._rejections)),
                        KeyValue(key='last_rejection', value=self._last_rejection)]))
            self.diagnostics.publish(msg)
            return
        level = _LEVELS[master.state]
        for axis, feedback in zip(master.axes, master.feedback()):
            statusword, position, _, feedback_age, heartbeat_age = feedback
            state = axis.state
            values = {
                'cia402_state': state.value if state else 'unknown',
                'statusword': '' if statusword is None else f'0x{statusword:04X}',
                'position': '' if position is None else f'{position:.9f}',
                'last_emcy': axis.last_emcy,
                'heartbeat_age': '' if heartbeat_age is None else f'{heartbeat_age:.3f}',
                'feedback_age': '' if feedback_age is None else f'{feedback_age:.3f}',
                'homed': str(axis.homed).lower(),
                'not_homed_because': axis.unreferenced,
                'last_homing': axis.homing_record,
                'stalled': axis.stalled,
                'malformed_frames': str(axis.malformed_frames),
                'callback_errors': str(axis.callback_errors.count),
                'last_callback_error': axis.callback_errors.last,
                'driver_state': master.state.value,
                'warnings': '; '.join(axis.warnings),
            }
            msg.status.append(DiagnosticStatus(
                level=DiagnosticStatus.ERROR if axis.stalled or axis.callback_errors.count
                else level,
                name=f'crossstrip_driver: {axis.config.joint}', message=master.reason,
                hardware_id=f'canopen node {axis.config.node_id}',
                values=[KeyValue(key=k, value=v) for k, v in values.items()]))
        bus = master.network.bus
        bus_state = getattr(getattr(bus, 'state', None), 'name', 'unknown') if bus else 'closed'
        heartbeat = master.heartbeat
        values = {
            'bus_state': bus_state, 'error_frames': str(master.bus_watch.count),
            'fault': master.fault, 'rejected_commands': str(self._rejections),
            'last_rejection': self._last_rejection,
            'heartbeat_age': f'{heartbeat.age():.3f}', 'heartbeat_errors': str(heartbeat.errors),
            'heartbeat_last_error': heartbeat.last_error,
            'longest_cycle_gap': f'{master.awake.longest_gap:.3f}',
        }
        msg.status.append(DiagnosticStatus(
            level=DiagnosticStatus.ERROR if master.state is DriverState.FAULT
            else DiagnosticStatus.OK,
            name='crossstrip_driver: bus', message=master.reason,
            hardware_id=f'{master.config.can_interface}:{master.config.can_channel}',
            values=[KeyValue(key=k, value=v) for k, v in values.items()]))
        self.diagnostics.publish(msg)

    def close(self):
        """Stop and disable the drives (Ctrl-C, SIGTERM, end of a test); note a clean stop."""
        master = getattr(self, 'master', None)
        if master is None or master.state is DriverState.STOPPED:
            return
        with self._lock:
            master.shutdown()
            # Where the slides came to rest (the last feedback before the bus closed).
            joints = {name: feedback.position for name, feedback in
                      zip(master.joints, master.feedback()) if feedback.position is not None}
        try:
            self.session.mark_stopped(joints)
        except OSError as error:
            self._log('error', f'could not record the clean stop in the session record: '
                               f'{error}')
        where = ', '.join(f'{k} {v:.6f} m' for k, v in joints.items()) or 'no drive heard'
        BACKGROUND.flush()
        # A logger of its own: after a signal the node's rosout publisher is already gone.
        # Not to rosout: after a signal the node's publisher is gone. Named by the node's full
        # name, so two drivers in two namespaces stay apart in the log.
        after_shutdown(self.get_logger()).info(
            f'stopped: drives quick-stopped, disabled at standstill and pre-operational '
            f'({where})')


def main(argv=None):
    """Entry point of ``ros2 run crossstrip_ros driver``."""
    announce_often()                # before rclpy starts: late joiners find the driver at once
    return run(DriverNode, argv, NAME, SUMMARY, PARAMETERS, TOPICS)


if __name__ == '__main__':
    sys.exit(main())
