"""
The driver node's parameters, topics and limits, and the master's configuration from them.

Also the run-time parameter changes: checked by the start-up rules, a new profile written to both
drives all or nothing (:class:`LiveParameters`, a part of :class:`DriverNode`).
"""

from concurrent.futures import TimeoutError as FutureTimeout
import time

from crossstrip_ros.driver import AxisConfig, MasterConfig
from crossstrip_ros.driver.requests import CycleClosed
from crossstrip_ros.driver.state import DriverState
from crossstrip_ros.nodes.parameters import accepted, ParameterSpec, proposed, refused, settable
from crossstrip_ros.resources import shared_file
from diagnostic_msgs.msg import DiagnosticStatus


NAME = 'driver'
SUMMARY = ('Runs node crossstrip_driver: boots, configures, enables and homes the two CiA 402 '
           'slide drives (q1: strip insertion, q2: crossover disc) over CANopen, publishes their '
           'joint states and its own state, executes joint commands and trajectories within '
           'the joint limits, and quick-stops both axes on any fault.')
TOPICS = (
    'publishes  joint_states (sensor_msgs/JointState): measured positions (m), velocities (m/s)',
    'publishes  driver_state (diagnostic_msgs/DiagnosticStatus, latched, liveliness): starting,',
    '           homing, ready, halted, fault or stopped, the reason, each joint homed or not,',
    '           the profile velocity and acceleration, the refused commands and the last one',
    'publishes  diagnostics (diagnostic_msgs/DiagnosticArray): per-axis drive state and faults',
    'subscribes joint_command (sensor_msgs/JointState): position set-points by joint name',
    'subscribes joint_trajectory (trajectory_msgs/JointTrajectory): timed set-points',
    'service    ~/enable (std_srvs/SetBool), ~/home, ~/halt, ~/recover (std_srvs/Trigger):',
    '           each answers when done (ready for motion), or with the reason it failed',
    "service    ~/sdo_read (crossstrip_interfaces/SdoRead), ~/sdo_write (SdoWrite): a drive's",
    '           dictionary by joint name, typed by its EDS; a write to what the driver',
    '           configures, or while the axis is powered, is refused with the reason',
    'service    ~/nmt (crossstrip_interfaces/Nmt): start, stop, pre-operational, reset-node,',
    '           reset-communication to one drive while disabled; a reset boots it again',
    'service    ~/change_state, ~/get_state, ... (lifecycle_msgs): a managed (lifecycle) node',
)
PARAMETERS = (
    ParameterSpec('can_interface', 'virtual', 'python-can interface (virtual, socketcan, pcan, '
                  'remote, ...)'),
    ParameterSpec('can_channel', 'crossstrip', 'python-can channel (e.g. can0, vcan0)'),
    ParameterSpec('can_bitrate', 1000000, 'CAN bit rate (bit/s)', 10000, 1000000),
    ParameterSpec('can_log', '', 'every CAN frame the driver sends and receives into this file; '
                  "the format by its extension (.log candump, .asc, .blf, .csv); '' none"),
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
REQUEST_TIMEOUT = 1.0     # s for the control cycle to take posted work (it runs every cycle)
ANSWER_MARGIN = 1.0       # s past a waiter's own deadline before its caller stops waiting
MAX_WAITING_STOPS = 2     # halt and enable-false calls waiting for standstill at once;
#                           more stop all the same and answer at once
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
    names = ('can_interface', 'can_channel', 'can_bitrate', 'can_log', 'master_node_id',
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


class LiveParameters:
    """
    Run-time parameter changes of the driver node (a part of DriverNode).

    The parameter service waits here, in the node's default callback group, never in the one
    of the commands and stops: a profile write that waits for a silent drive delays no stop.
    The SDO work runs on the axes' workers and the control cycle takes its outcome; this only
    waits for it, with a deadline.
    """

    def _on_set_parameters(self, parameters):
        """Check run-time changes by the start-up rules; write a new profile to the drives."""
        values = proposed(self.values, parameters)
        try:
            config = master_config(values)
        except ValueError as error:
            return refused(error)
        if any(p.name in _PROFILE for p in parameters):
            error = self._write_profile(config, master_config(self.values))
            if error:
                return refused(error)
        self._cycle.period = 1.0 / values['state_rate']
        stall = config.cycle_stall_timeout
        self._requests.post(lambda: self._set_stall_timeout(stall))
        self.values = values            # replaced whole: the cycle reads it, never half-made
        return accepted(self.get_logger(), parameters)

    def _set_stall_timeout(self, seconds):
        if self.master is not None:
            self.master.cycle_stall_timeout = seconds

    def _write_profile(self, config, old):
        """
        Write a new profile to both drives; return why it failed ('' when both hold it).

        All or nothing: when one drive's writes fail, the other is written back to the old
        profile, and the parameters stay as they were. A write that does not answer in time
        is given up: if it lands later, the axis writes the old profile back and says so.
        """
        timeout = 2.0 * config.sdo_timeout * len(_PROFILE)
        started = self._on_cycle_now(lambda: [] if self.master is None else
                                     self.master.set_profile(config.axes))
        if isinstance(started, str):
            return f'profile not changed: {started}'
        errors = self._wait_for_writes(started, timeout)
        if not errors:
            return ''
        keep = set(errors)

        def write_back():
            back, refused_now = [], {}
            for axis, before in zip(self.master.axes, old.axes):
                if axis.config.joint not in keep and axis.config != before:
                    try:
                        back.append(axis.set_profile(before))
                    except ValueError as error:
                        refused_now[axis.config.joint] = str(error)
            return back, refused_now

        again = self._on_cycle_now(write_back)
        if isinstance(again, str):
            again = {'both': again}
        else:
            back, again = again
            again.update(self._wait_for_writes(back, timeout))
        said = '; '.join(f'{joint}: {error}' for joint, error in errors.items())
        undone = '; '.join(f'{joint}: {error}' for joint, error in again.items())
        return (f'writing the profile to the drives failed: {said}; the old profile is kept'
                + (f' (writing it back failed: {undone})' if undone else ''))

    def _on_cycle_now(self, work):
        """Return what ``work()`` returns on the control cycle, or why it could not run (str)."""
        def refusing():
            try:
                return work()
            except ValueError as error:     # a refusal (not configured, beyond the maxima)
                return str(error)

        future = self._requests.post(refusing)
        try:
            return future.result(REQUEST_TIMEOUT)
        except FutureTimeout:
            return f'the control cycle did not take the request within {REQUEST_TIMEOUT:g} s'
        except CycleClosed as closed:
            return str(closed)

    def _wait_for_writes(self, writes, timeout):
        """Wait for ProfileWrites until ``timeout`` s from now; return {joint: error}."""
        deadline = time.monotonic() + timeout
        errors = {}
        for write in writes:
            joint = write.config.joint
            try:
                write.done.result(max(deadline - time.monotonic(), 0.0))
            except FutureTimeout:
                errors[joint] = (f'no answer within {timeout:g} s (the drive does not answer '
                                 f'SDO: if the write lands later, the old profile is written '
                                 f'back)')
                self._requests.post(write.abandon, first=True)
            except Exception as error:      # noqa: B902 - SDO, CAN and timeout errors alike
                errors[joint] = str(error) or type(error).__name__
        return errors
