"""
``ros2 run crossstrip_ros driver``: node ``crossstrip_driver``, the two slides over CAN.

A thin shell around :class:`crossstrip_ros.driver.SlideMaster`: parameters in, joint states
and diagnostics out, commands and services passed on. The master's step runs from a timer.
"""

import sys
import time

from crossstrip_ros.canbus import BusError
from crossstrip_ros.driver import AxisConfig, MasterConfig, SlideMaster
from crossstrip_ros.driver.commands import parse_joint_command, parse_trajectory, \
    TrajectoryPlayer
from crossstrip_ros.driver.state import DriverState
from crossstrip_ros.nodes import qos
from crossstrip_ros.nodes.lifecycle import run, StartupError
from crossstrip_ros.nodes.parameters import declare_all, ParameterSpec
from crossstrip_ros.resources import shared_file
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_srvs.srv import SetBool, Trigger
from trajectory_msgs.msg import JointTrajectory

NAME = 'driver'
SUMMARY = ('Runs node crossstrip_driver: boots, configures, enables and homes the two CiA 402 '
           'slide drives (q1: strip insertion, q2: crossover disc) over CANopen, publishes their '
           'joint states, executes joint commands and trajectories within the joint limits, and '
           'quick-stops both axes on any fault.')
TOPICS = (
    'publishes  joint_states (sensor_msgs/JointState): measured positions (m), velocities (m/s)',
    'publishes  diagnostics (diagnostic_msgs/DiagnosticArray): per-axis drive state and faults',
    'subscribes joint_command (sensor_msgs/JointState): position set-points by joint name',
    'subscribes joint_trajectory (trajectory_msgs/JointTrajectory): timed set-points',
    'service    ~/enable (std_srvs/SetBool), ~/home, ~/halt, ~/recover (std_srvs/Trigger)',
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
    ParameterSpec('profile_velocity', [0.01, 0.01], 'profile velocity of each axis (m/s)'),
    ParameterSpec('profile_acceleration', [0.1, 0.1], 'profile acceleration of each axis '
                  '(m/s^2)'),
    ParameterSpec('profile_deceleration', [0.1, 0.1], 'profile deceleration of each axis '
                  '(m/s^2)'),
    ParameterSpec('home_on_start', True, 'home both axes once they are enabled at start'),
    ParameterSpec('homing_method', 35, 'CiA 402 homing method (0x6098) of both axes', -128, 127),
    ParameterSpec('homing_speed', 0.002, 'homing speed, search for the switch (m/s)', 1e-6, 1.0),
    ParameterSpec('homing_acceleration', 0.05, 'homing acceleration (m/s^2)', 1e-6, 100.0),
    ParameterSpec('homing_timeout', 30.0, 'time allowed for homing (s)', 0.1, 600.0),
    ParameterSpec('master_node_id', 127, 'node id of our heartbeat', 1, 127),
    ParameterSpec('heartbeat_period', 0.05, 'heartbeat period of the master and the drives (s)',
                  0.001, 10.0),
    ParameterSpec('heartbeat_timeout', 0.2, 'a drive silent this long is lost (s)', 0.002, 60.0),
    ParameterSpec('consumer_timeout', 0.2, 'the drives fault if our heartbeat stops this long '
                  '(s)', 0.002, 60.0),
    ParameterSpec('feedback_period', 0.005, 'TPDO period (s): event timer, or SYNC period with '
                  'feedback_sync', 0.001, 1.0),
    ParameterSpec('feedback_sync', False, 'drive the TPDOs by SYNC instead of event timers'),
    ParameterSpec('stale_timeout', 0.1, 'feedback older than this is stale (s)', 0.002, 10.0),
    ParameterSpec('boot_timeout', 2.0, 'wait for a boot-up message (s)', 0.01, 60.0),
    ParameterSpec('boot_retries', 2, 'NMT resets to try more before giving up', 0, 100),
    ParameterSpec('sdo_timeout', 0.3, 'SDO answer timeout (s)', 0.001, 10.0),
    ParameterSpec('state_rate', 100.0, 'joint_states rate and control cycle (Hz)', 1.0, 2000.0),
    ParameterSpec('diagnostics_rate', 1.0, 'diagnostics rate (Hz); also sent on every change',
                  0.01, 100.0),
)


def master_config(values):
    """Build the MasterConfig from the parameter values; raise ValueError naming a parameter."""
    joints = list(values['joint_names'])
    if len(joints) != 2 or len(set(joints)) != 2 or not all(joints):
        raise ValueError(f'parameter joint_names must name two different joints, got {joints}')
    for name in ('node_ids', 'eds_files', 'counts_per_meter', 'offsets', 'profile_velocity',
                 'profile_acceleration', 'profile_deceleration'):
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
                homing_method=values['homing_method'], homing_speed=values['homing_speed'],
                homing_zero_speed=values['homing_speed'] / 4.0,
                homing_acceleration=values['homing_acceleration']))
        except ValueError as error:
            raise ValueError(f'parameters of joint {joint}: {error}') from None
    names = ('can_interface', 'can_channel', 'can_bitrate', 'master_node_id',
             'heartbeat_period', 'heartbeat_timeout', 'consumer_timeout', 'feedback_period',
             'feedback_sync', 'stale_timeout', 'boot_timeout', 'boot_retries', 'sdo_timeout',
             'homing_timeout')
    return MasterConfig(axes=tuple(axes), **{name: values[name] for name in names})


class DriverNode(Node):
    """Node crossstrip_driver."""

    def __init__(self, bus=None, **node_kwargs):
        super().__init__('crossstrip_driver', **node_kwargs)
        self.values = declare_all(self, PARAMETERS)
        config = master_config(self.values)
        try:
            self.master = SlideMaster(config, bus=bus, home_on_start=self.values['home_on_start'])
        except BusError as error:
            raise StartupError(str(error)) from None
        self._trajectory = None
        self._last_status = None
        self._rejections = 0
        self._last_rejection = ''
        self.joint_states = self.create_publisher(JointState, 'joint_states', qos.JOINT_STATES)
        self.diagnostics = self.create_publisher(DiagnosticArray, 'diagnostics',
                                                 qos.DIAGNOSTICS)
        self.create_subscription(JointState, 'joint_command', self._on_joint_command,
                                 qos.COMMANDS)
        self.create_subscription(JointTrajectory, 'joint_trajectory', self._on_trajectory,
                                 qos.COMMANDS)
        self.create_service(SetBool, '~/enable', self._on_enable)
        self.create_service(Trigger, '~/home', self._trigger(self.master.home))
        self.create_service(Trigger, '~/halt', self._trigger(self._halt))
        self.create_service(Trigger, '~/recover', self._trigger(self.master.recover))
        self.create_timer(1.0 / self.values['state_rate'], self._on_cycle)
        self.create_timer(1.0 / self.values['diagnostics_rate'], self._publish_diagnostics)
        self.master.start()
        self.get_logger().info(f'booting drives {list(self.values["node_ids"])} on '
                               f'{config.can_interface}:{config.can_channel}')

    # -- inputs ---------------------------------------------------------------------------

    def _reject(self, what, reason):
        """Log a rejected command and show it on diagnostics at once (with the count)."""
        self._rejections += 1
        self._last_rejection = f'{what} rejected: {reason}'
        self.get_logger().warning(self._last_rejection)
        self._publish_diagnostics()

    def _on_joint_command(self, msg):
        try:
            positions = parse_joint_command(msg.name, msg.position, self.master.joints)
        except ValueError as error:
            self._reject('joint_command', error)
            return
        self._trajectory = None
        accepted, reason = self.master.move(positions)
        if not accepted:
            self._reject('joint_command', reason)

    def _on_trajectory(self, msg):
        points = [(point.positions, point.time_from_start.sec
                   + point.time_from_start.nanosec * 1e-9) for point in msg.points]
        try:
            plan = parse_trajectory(msg.joint_names, points, self.master.joints)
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
        start = time.monotonic()
        stamp = msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9
        if stamp > 0.0:
            start += stamp - self.get_clock().now().nanoseconds * 1e-9
        self._trajectory = TrajectoryPlayer(plan, start)

    def _on_enable(self, request, response):
        response.success, response.message = self.master.enable(request.data)
        self._log_service('enable' if request.data else 'disable', response)
        return response

    def _halt(self):
        self._trajectory = None
        return self.master.halt()

    def _trigger(self, command):
        def serve(request, response):
            response.success, response.message = command()
            self._log_service(command.__name__.strip('_'), response)
            return response
        return serve

    def _log_service(self, name, response):
        # rclpy ties a severity to each call site: one call per severity.
        if response.success:
            self.get_logger().info(f'{name}: {response.message}')
        else:
            self.get_logger().warning(f'{name}: {response.message}')

    # -- the cycle ------------------------------------------------------------------------

    def _on_cycle(self):
        for level, message in self.master.step():
            if level == 'error':
                self.get_logger().error(message)
            else:
                self.get_logger().info(message)
        if self._trajectory is not None:
            target = self._trajectory.due(time.monotonic())
            if target is not None:
                accepted, reason = self.master.move(target)
                if not accepted:
                    self.get_logger().warning(f'joint_trajectory stopped: {reason}')
                    self._trajectory = None
            if self._trajectory is not None and self._trajectory.done:
                self._trajectory = None
        self._publish_joint_states()
        if self.master.state is not self._last_status:
            self._last_status = self.master.state
            self._publish_diagnostics()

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

    def _publish_diagnostics(self):
        msg = DiagnosticArray()
        msg.header.stamp = self.get_clock().now().to_msg()
        master = self.master
        for axis, feedback in zip(master.axes, master.feedback()):
            statusword, position, _, feedback_age, heartbeat_age = feedback
            state = axis.state
            if master.state is DriverState.FAULT:
                level = DiagnosticStatus.ERROR
            elif master.state is DriverState.READY:
                level = DiagnosticStatus.OK
            else:
                level = DiagnosticStatus.WARN
            values = {
                'cia402_state': state.value if state else 'unknown',
                'statusword': '' if statusword is None else f'0x{statusword:04X}',
                'position': '' if position is None else f'{position:.9f}',
                'last_emcy': axis.last_emcy,
                'heartbeat_age': '' if heartbeat_age is None else f'{heartbeat_age:.3f}',
                'feedback_age': '' if feedback_age is None else f'{feedback_age:.3f}',
                'homed': str(axis.homed).lower(),
                'driver_state': master.state.value,
                'warnings': '; '.join(axis.warnings),
            }
            msg.status.append(DiagnosticStatus(
                level=level, name=f'crossstrip_driver: {axis.config.joint}',
                message=master.describe(),
                hardware_id=f'canopen node {axis.config.node_id}',
                values=[KeyValue(key=k, value=v) for k, v in values.items()]))
        bus = master.network.bus
        bus_state = getattr(getattr(bus, 'state', None), 'name', 'unknown') if bus else 'closed'
        msg.status.append(DiagnosticStatus(
            level=DiagnosticStatus.ERROR if master.state is DriverState.FAULT
            else DiagnosticStatus.OK,
            name='crossstrip_driver: bus', message=master.describe(),
            hardware_id=f'{master.config.can_interface}:{master.config.can_channel}',
            values=[KeyValue(key='bus_state', value=bus_state),
                    KeyValue(key='error_frames', value=str(master.bus_watch.count)),
                    KeyValue(key='fault', value=master.fault),
                    KeyValue(key='rejected_commands', value=str(self._rejections)),
                    KeyValue(key='last_rejection', value=self._last_rejection)]))
        self.diagnostics.publish(msg)

    def close(self):
        """Stop and disable the drives (Ctrl-C, SIGTERM, end of a test)."""
        if getattr(self, 'master', None) is not None \
                and self.master.state is not DriverState.STOPPED:
            self.master.shutdown()


def main(argv=None):
    """Entry point of ``ros2 run crossstrip_ros driver``."""
    return run(DriverNode, argv, NAME, SUMMARY, PARAMETERS, TOPICS)


if __name__ == '__main__':
    sys.exit(main())
