"""
``ros2 run crossstrip_ros trajectory``: node ``crossstrip_trajectory``.

Tip goals to inverse kinematics, joint commands, the hysteresis dither, and goal_status.
"""

import math
import sys
import time

from crossstrip_ros.driver.state import DriverState
from crossstrip_ros.nodes import qos
from crossstrip_ros.nodes.diagnostic_names import diagnostic_name
from crossstrip_ros.nodes.discovery import announce_often
from crossstrip_ros.nodes.lifetime import destroy_actions, destroyed_if_it_fails
from crossstrip_ros.nodes.move_tip_server import MoveTipServer
from crossstrip_ros.nodes.parameters import accepted, declare_all, model_from, \
    ParameterSpec, proposed, refused, ROBOT_PARAMETERS, settable
from crossstrip_ros.nodes.process import run
from crossstrip_ros.nodes.value_text import value_text
from crossstrip_ros.trajectory import goal_id_from_stamp, GoalExecutor, Settings, TipGoal
from crossstrip_ros.trajectory.executor import STOP
from crossstrip_ros.trajectory.goals import ERROR
from crossstrip_ros.trajectory.servo import Servo, Twist
from crossstrip_ros.trajectory.tip_path import TipPath
from crossstrip_ros.validation import is_finite_number
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import PointStamped, TwistStamped
from rclpy.duration import Duration
from rclpy.event_handler import SubscriptionEventCallbacks
from rclpy.node import Node
from rclpy.time import Time
from sensor_msgs.msg import JointState
from std_srvs.srv import Trigger
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

NAME = 'trajectory'
SUMMARY = ('Runs node crossstrip_trajectory: takes planar tip goals, solves the inverse '
           'kinematics within the joint limits from the measured joints, commands the driver, '
           'waits for arrival, dithers q1 by +/-dither_amplitude for dither_cycles cycles, ends '
           'at the set point, and reports the life of every goal on goal_status.')
TOPICS = (
    'subscribes tip_goal (geometry_msgs/PointStamped): frame crossstrip_base or empty, y = 0',
    'subscribes joint_states (sensor_msgs/JointState); tip_measured (geometry_msgs/',
    '           PointStamped, in base_frame): measured tip for goal values and closed loop',
    'subscribes driver_state (diagnostic_msgs/',
    '           DiagnosticStatus, latched, liveliness): goals only while the driver is ready;',
    '           moves timed by its profile; a goal whose motion it refuses ends aborted',
    'publishes  joint_command (sensor_msgs/JointState): set-points for the driver',
    'publishes  joint_trajectory (trajectory_msgs/JointTrajectory): an empty one stops the',
    '           slides (cancel, abort: they brake to a hold; the goal ends at rest)',
    'publishes  goal_status (diagnostic_msgs/DiagnosticStatus): accepted, executing, succeeded, '
    'rejected, aborted, preempted, canceled; reliable, transient local',
    'subscribes tip_twist (geometry_msgs/TwistStamped, frame crossstrip_base or empty):',
    '           resolved-rate teleoperation, linear x and z (m/s); none for servo_timeout:',
    '           the slides brake to a hold; a twist preempts a goal, a goal the stream',
    "publishes  diagnostics (diagnostic_msgs/DiagnosticArray): the servo's state at each",
    '           change (idle, active, limited, near singular, stopped by timeout), and why a',
    '           command was ignored or clamped',
    'service    ~/cancel (std_srvs/Trigger): cancel the active goal',
    'action     move_tip (crossstrip_interfaces/action/MoveTip): a tip goal with feedback, '
    'cancel and a result; one goal at a time with tip_goal',
)
PARAMETERS = ROBOT_PARAMETERS + (
    ParameterSpec('base_frame', 'crossstrip_base', 'the frame tip goals must be in (or empty)'),
    ParameterSpec('joint_names', ['q1', 'q2'], 'names of q1 and q2'),
    ParameterSpec('q1_limits', [-0.004, 0.004], 'q1 limits for the inverse kinematics (m)'),
    ParameterSpec('q2_limits', [0.020, 0.050], 'q2 limits for the inverse kinematics (m)'),
    settable('dither_enabled', True, 'run the hysteresis dither after each move'),
    settable('dither_amplitude', 0.001, 'dither amplitude on q1 (m)', 0.0, 0.1),
    settable('dither_cycles', 5, 'dither cycles', 0, 1000),
    settable('position_tolerance', 2e-6, 'arrived when every joint is this close (m)',
             1e-9, 0.01),
    settable('velocity_tolerance', 1e-4, 'and moves slower than this (m/s)', 0.0, 1.0),
    settable('settle_time', 0.0, 'for this long (s)', 0.0, 10.0),
    settable('goal_timeout', 60.0, 'abort a goal not done within this time (s)', 0.01,
             3600.0),
    settable('joint_states_timeout', 0.5, 'joint states stopped this long: the slides are '
             'told to hold and the goal pauses (s)', 0.01, 60.0),
    settable('joint_states_pause', 1.0, 'a paused goal (late joint states, a driver whose '
             'state lapsed) resumes from where the slides stand if they are back within this '
             'long, else aborts; 0 aborts at once (s)', 0.0, 60.0),
    settable('ready_wait', 1.0, 'a goal that comes before the first driver_state, or while '
             'joint states are late, waits this long for them before it is rejected (s)',
             0.0, 60.0),
    settable('unreachable_policy', 'reject', "unreachable goals: 'reject' or 'nearest' "
             '(move to the nearest reachable point)'),
    settable('out_of_plane_tolerance', 0.001, 'largest |y| of a goal (m)', 0.0, 1.0),
    settable('closed_loop', False, 'after the move and the dither, correct the joints from '
             'tip_measured until the measured in-plane error is within the tolerance; the '
             'servo (tip_twist) corrects the tip by tip_measured too'),
    settable('closed_loop_tolerance', 0.0002, 'closed loop: the averaged measured in-plane '
             'error to reach (m)', 1e-6, 0.1),
    settable('closed_loop_iterations', 8, 'closed loop: corrections before aborting', 1,
             100),
    settable('closed_loop_samples', 15, 'tip_measured frames averaged per measurement '
             '(open and closed loop)', 1, 1000),
    settable('closed_loop_timeout', 1.0, 'no fresh tip_measured for this long: closed loop '
             'aborts, open loop reports no measurement (s)', 0.01, 60.0),
    settable('closed_loop_outlier', 0.002, 'a frame this far from the median of the '
             'frames is an outlier, dropped (m)', 1e-5, 1.0),
    settable('tip_path', 'straight', "how the tip goes to a goal: 'straight' (along the "
             "segment from where it is, a timed joint path) or 'joint' (each slide on its own "
             'profile)'),
    settable('tip_path_fallback', 'joint', 'a straight line that leaves the workspace or the '
             "joint limits: 'joint' (move in joint space, said in the goal's status) or "
             "'reject'"),
    settable('profile_velocity', [0.01, 0.01], 'the profile velocity of each axis straight '
             'moves are timed within until the driver says its own on driver_state (m/s)'),
    settable('profile_acceleration', [0.1, 0.1], 'the profile acceleration of each axis '
             'straight moves are timed within until the driver says its own (m/s^2)'),
    settable('dither_max_sweep', 0.0, 'the farthest the dither may move the model tip from '
             'the goal (m): the q1 amplitude (and a q2 motion with it) chosen per goal; '
             "0: unbounded, the paper's +/-dither_amplitude", 0.0, 0.1),
    settable('servo_timeout', 0.1, 'no tip_twist for this long: the slides brake to a hold '
             "(s); each command's trajectory reaches 0.05 s ahead, whatever this is", 0.01,
             10.0),
    settable('servo_max_speed', 0.01, 'a tip_twist faster than this is clamped to it (m/s)',
             1e-5, 1.0),
)
_LEVELS = {0: DiagnosticStatus.OK, 1: DiagnosticStatus.WARN, 2: DiagnosticStatus.ERROR}
STOP_ACK_TIMEOUT = 1.0      # s the node waits at its end for the driver to have its stop


RUN_TIME = tuple(spec.name for spec in PARAMETERS if not spec.read_only)
_SETTINGS = ('q1_limits', 'q2_limits', 'base_frame', 'out_of_plane_tolerance', 'dither_enabled',
             'dither_amplitude', 'dither_cycles', 'position_tolerance', 'velocity_tolerance',
             'settle_time', 'goal_timeout', 'joint_states_timeout', 'joint_states_pause',
             'ready_wait',
             'unreachable_policy',
             'closed_loop', 'closed_loop_tolerance', 'closed_loop_iterations',
             'closed_loop_samples', 'closed_loop_timeout', 'closed_loop_outlier',
             'tip_path', 'tip_path_fallback', 'dither_max_sweep', 'servo_timeout',
             'servo_max_speed')


def settings_from(values):
    """Return the executor's Settings of the parameter values (ValueError if inconsistent)."""
    settings = {name: values[name] for name in _SETTINGS}
    settings['q1_limits'], settings['q2_limits'] = (tuple(values['q1_limits']),
                                                    tuple(values['q2_limits']))
    for name in ('profile_velocity', 'profile_acceleration'):
        settings[name] = tuple(values[name])
    return Settings(**settings)


def _timed_trajectory(joint_names, path):
    """Return the JointTrajectory of a straight move (stamp 0: the driver starts on receipt)."""
    msg = JointTrajectory(joint_names=joint_names)
    for seconds, (q1, q2) in zip(path.times, path.joints):
        point = JointTrajectoryPoint(positions=[float(q1), float(q2)])
        point.time_from_start.sec, point.time_from_start.nanosec = divmod(
            int(round(seconds * 1e9)), 10 ** 9)
        msg.points.append(point)
    return msg


def driver_profile(values):
    """Return the driver's (velocities, accelerations) from driver_state's values, or None."""
    try:
        profile = tuple(tuple(float(v) for v in values[name].split(','))
                        for name in ('profile_velocity', 'profile_acceleration'))
    except (KeyError, ValueError):
        return None                     # an older driver, or one that does not say it
    if all(len(p) == 2 and all(math.isfinite(v) and v > 0.0 for v in p) for p in profile):
        return profile
    return None


class TrajectoryNode(Node):
    """Node crossstrip_trajectory."""

    def __init__(self, **node_kwargs):
        super().__init__('crossstrip_trajectory', **node_kwargs)
        with destroyed_if_it_fails(self):
            v = self.values = declare_all(self, PARAMETERS)
            self.joint_names = list(v['joint_names'])
            if len(self.joint_names) != 2:
                raise ValueError(f'parameter joint_names must name q1 and q2, got '
                                 f'{self.joint_names}')
            for name in ('q1_limits', 'q2_limits'):
                if len(v[name]) != 2 or not v[name][0] < v[name][1]:
                    raise ValueError(f'parameter {name} must be [lower, upper], got '
                                     f'{list(v[name])}')
            q2_lower, q2_upper = v['q2_limits']
            if q2_lower < v['q2_offset'] or q2_upper > v['q2_offset'] + v['length']:
                raise ValueError(f'parameter q2_limits must lie within [q2_offset, q2_offset + '
                                 f'length], got {list(v["q2_limits"])}')
            model = model_from(v)
            settings = settings_from(v)
            self.goals = GoalExecutor(model, settings)
            self.servo = Servo(model, settings)
            self._tracked = None        # the tracker's last tip (x, z, taken), for the servo
            self.goal_status = self.create_publisher(DiagnosticStatus, 'goal_status',
                                                     qos.GOAL_STATUS)
            self.joint_command = self.create_publisher(JointState, 'joint_command', qos.COMMANDS)
            self.joint_trajectory = self.create_publisher(JointTrajectory, 'joint_trajectory',
                                                          qos.COMMANDS)
            # First: a round of the executor takes subscriptions in the order they were made;
            # a goal is judged by the driver_state that came with it, not the one before.
            self.create_subscription(
                DiagnosticStatus, 'driver_state', self._on_driver_state, qos.DRIVER_STATE,
                event_callbacks=SubscriptionEventCallbacks(liveliness=self._on_driver_liveliness))
            self.create_subscription(PointStamped, 'tip_goal', self._on_goal, qos.COMMANDS)
            self.create_subscription(JointState, 'joint_states', self._on_joint_state,
                                     qos.SENSOR_STREAM)
            self.create_subscription(PointStamped, 'tip_measured', self._on_tip_measured,
                                     qos.SENSOR_STREAM)
            self.diagnostics = self.create_publisher(DiagnosticArray, 'diagnostics',
                                                     qos.DIAGNOSTICS)
            self.create_subscription(TwistStamped, 'tip_twist', self._on_twist,
                                     qos.SENSOR_STREAM)
            self.create_service(Trigger, '~/cancel', self._on_cancel)
            self.move_tip = MoveTipServer(self)
            self.create_timer(0.02, self._on_tick)
            self.add_on_set_parameters_callback(self._on_set_parameters)
            dither = (f"dither q1 +/-{v['dither_amplitude']} m x {v['dither_cycles']}"
                      if v['dither_enabled'] and v['dither_cycles'] > 0 else 'no dither')
            sweep = f", sweep within {v['dither_max_sweep']} m" if v['dither_max_sweep'] else ''
            loop = (f"closed loop on tip_measured to {v['closed_loop_tolerance']} m (at most "
                    f"{v['closed_loop_iterations']} corrections)" if v['closed_loop']
                    else 'open loop')
            self.get_logger().info(
                f"tip goals in {v['base_frame']}: IK within q1 {list(v['q1_limits'])} m, q2 "
                f"{list(v['q2_limits'])} m, {v['tip_path']} tip moves, {dither}{sweep}, {loop}, "
                f"unreachable: {v['unreachable_policy']}; waiting for the driver (driver_state)")

    def _on_set_parameters(self, parameters):
        """Check run-time changes by the start-up rules; they apply from the next goal on."""
        values = proposed(self.values, parameters)
        try:
            settings = settings_from(values)
        except ValueError as error:
            return refused(error)
        self.values = values
        self.goals.reconfigure(settings)
        self.servo.reconfigure(settings)
        return accepted(self.get_logger(), parameters, ' (from the next goal on)')

    def _apply(self, result):
        statuses, set_point = result
        for status in statuses:
            msg = DiagnosticStatus(level=_LEVELS[status.level], name=diagnostic_name(self),
                                   message=status.state.value, hardware_id=status.goal_id)
            values = dict(status.values, reason=status.reason)
            msg.values = [KeyValue(key=k, value=value_text(k, val)) for k, val in values.items()]
            self.goal_status.publish(msg)
            self.move_tip.on_status(status)
            if status.level == ERROR:
                self.get_logger().warning(f'goal {status.goal_id} {status.state}: '
                                          f'{status.reason}')
            elif status.state.terminal:
                self.get_logger().info(f'goal {status.goal_id} {status.state}')
        if set_point is STOP:
            # As to joint_trajectory_controller: an empty trajectory stops the slides; the
            # driver brakes them on the profile deceleration and holds.
            self.joint_trajectory.publish(JointTrajectory(joint_names=self.joint_names))
        elif isinstance(set_point, TipPath):
            self.joint_trajectory.publish(_timed_trajectory(self.joint_names, set_point))
        elif set_point is not None:
            self.joint_command.publish(JointState(name=self.joint_names,
                                                  position=[float(set_point[0]),
                                                            float(set_point[1])]))

    def _on_goal(self, msg):
        stamp = msg.header.stamp
        if stamp.sec == 0 and stamp.nanosec == 0:
            # `ros2 topic pub` sends no stamp: stamped on receipt, so every goal id is unique.
            stamp = self.get_clock().now().to_msg()
        goal = TipGoal(goal_id_from_stamp(stamp.sec, stamp.nanosec),
                       msg.point.x, msg.point.y, msg.point.z, msg.header.frame_id)
        self.submit(goal)

    def reject(self, goal, reason):
        """Reject a goal that was judged and not taken (move_tip): on goal_status, logged."""
        self._apply(self.goals.rejected(goal, reason))

    def submit(self, goal):
        """Take a tip goal (from tip_goal or move_tip); one that is taken ends a servo stream."""
        self._apply(self.goals.submit(goal, time.monotonic()))
        if self.goals.active == goal.goal_id or self.goals.waiting == goal.goal_id:
            self._report(self.servo.goal_taken(goal.goal_id,
                                               self.get_clock().now().nanoseconds * 1e-9))

    def _on_twist(self, msg):
        now = time.monotonic()
        twist = Twist(msg.header.frame_id,
                      (msg.twist.linear.x, msg.twist.linear.y, msg.twist.linear.z),
                      (msg.twist.angular.x, msg.twist.angular.y, msg.twist.angular.z),
                      msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9)
        joints = self.goals.joints
        reports, motion = self.servo.command(twist, joints, self.goals.not_ready(now),
                                             self.goals.profile(), now, self._tracked)
        if motion is not None:
            self._apply(self.goals.yield_to_servo(now))
            # Stamp 0, as moveit_servo sends its trajectories: the driver plays each from its
            # receipt. Stamped now, one delivered later than its 0.05 s horizon (a driver
            # cycle 61 ms late, seen in an idle CI run) ended in the past and was refused:
            # 17 refused set-points in one stream. The horizon bounds the run-on either way.
            self.joint_trajectory.publish(_timed_trajectory(self.joint_names, motion))
        self._report(reports)

    def _report(self, reports):
        """Say the servo's reports on diagnostics (and in the log)."""
        if not reports:
            return
        array = DiagnosticArray()
        array.header.stamp = self.get_clock().now().to_msg()
        for report in reports:
            values = dict(report.values, state=report.state.value)
            array.status.append(DiagnosticStatus(
                level=_LEVELS[report.level], name=diagnostic_name(self, 'servo'),
                message=f'{report.state}: {report.message}' if report.message
                else str(report.state), hardware_id='tip_twist',
                values=[KeyValue(key=k, value=value_text(k, v)) for k, v in values.items()]))
            # One call site per severity: rclpy refuses a call site that changes it.
            if report.level:
                self.get_logger().warning(f'servo {array.status[-1].message}')
            else:
                self.get_logger().info(f'servo {array.status[-1].message}')
        self.diagnostics.publish(array)

    def _on_joint_state(self, msg):
        try:
            index = [list(msg.name).index(name) for name in self.joint_names]
            q1, q2 = (msg.position[i] for i in index)
            v1, v2 = (msg.velocity[i] for i in index) if len(msg.velocity) == len(msg.name) \
                else (0.0, 0.0)
        except (ValueError, IndexError):
            return
        if all(is_finite_number(value) for value in (q1, q2, v1, v2)):
            self._apply(self.goals.on_joint_state(q1, q2, v1, v2, time.monotonic()))

    def _on_tip_measured(self, msg):
        point = (msg.point.x, msg.point.y, msg.point.z)
        if msg.header.frame_id != self.values['base_frame']:
            self.get_logger().warning(
                f"tip_measured in frame '{msg.header.frame_id}' ignored (expected "
                f"'{self.values['base_frame']}')", throttle_duration_sec=5.0)
            return
        if not all(is_finite_number(v) for v in point):
            self.get_logger().warning(f'tip_measured {point} is not finite: ignored',
                                      throttle_duration_sec=5.0)
            return
        now = time.monotonic()
        # The frame's age by the ROS clock, on the monotonic clock the executor runs on.
        age = (self.get_clock().now() - Time.from_msg(msg.header.stamp)).nanoseconds * 1e-9
        taken = now - max(age, 0.0)
        self._tracked = (point[0], point[2], taken)
        self._apply(self.goals.on_tip_measured(*point, taken, now))

    def _on_driver_state(self, msg):
        values = {kv.key: kv.value for kv in msg.values}
        reason = values.get('reason', '') or msg.message
        now = time.monotonic()
        profile = driver_profile(values)
        if profile is not None:
            self.goals.use_driver_profile(*profile)
        ready = msg.message == DriverState.READY
        # The state first: a fault or a halt also cuts the trajectory playing short, which the
        # driver counts as a refusal; the goal ends for the fault, not for its consequence.
        if not ready:
            self._report(self.servo.end(f'driver not ready: {reason}'))
        self._apply(self.goals.on_driver_state(ready, reason, now))
        if values.get('rejected_commands', '').isdigit():
            count = int(values['rejected_commands'])
            if self.goals.refusals is not None and count > self.goals.refusals:
                self._report(self.servo.on_driver_refusal(values.get('last_rejection', '')))
            self._apply(self.goals.on_driver_refusals(count, values.get('last_rejection', ''),
                                                      now))

    def _on_driver_liveliness(self, info):
        if info.alive_count == 0:
            self._report(self.servo.end('driver gone: its driver_state lost liveliness'))
            self._apply(self.goals.on_driver_lost(
                'driver gone: its driver_state lost liveliness (the driver process stopped or '
                'hangs)', time.monotonic()))

    def _on_cancel(self, request, response):
        active = self.goals.active
        self._apply(self.goals.cancel(time.monotonic()))
        response.success = active is not None
        response.message = (f'goal {active} canceling: the slides brake to a hold, the goal '
                            f'ends canceled at rest' if active else 'no active goal')
        return response

    def _on_tick(self):
        now = time.monotonic()
        reports, stop = self.servo.tick(now)
        self._report(reports)
        self._apply(([], stop))
        self._apply(self.goals.tick(now))
        self.move_tip.tick()

    def destroy_node(self):
        """Destroy the node with its move_tip action server (rclpy's destroy_node leaves it)."""
        destroy_actions(self)
        super().destroy_node()

    def close(self):
        """
        Stop what the node set moving, and say what became of the goal still running.

        At SIGINT, SIGTERM or the end of a test: a goal or a stream that moves the slides
        gets its stop (an empty joint_trajectory, the driver brakes to a hold), and the node
        waits, up to ``STOP_ACK_TIMEOUT``, for the driver to have it before it goes.
        """
        active = self.goals.active or self.goals.stopping
        moving = self.servo.active
        try:
            if moving:
                self._report(self.servo.end('the trajectory node stopped'))
            if active is not None:
                braking = self.goals.stopping is not None        # its stop was sent: again
                statuses, set_point = self.goals.abort('the trajectory node stopped')
                self._apply((statuses, None))
                moving = moving or braking or set_point is STOP
            if moving:
                self._apply(([], STOP))
                if not self.joint_trajectory.wait_for_all_acked(
                        Duration(seconds=STOP_ACK_TIMEOUT)):
                    self.get_logger().error(
                        f'the stop was not acknowledged within {STOP_ACK_TIMEOUT} s: the '
                        f'driver may not have it (is it running?)')
            if active is not None:          # its end, for the clients that wait for it
                self.goal_status.wait_for_all_acked(Duration(seconds=STOP_ACK_TIMEOUT))
        except Exception as error:      # noqa: B902 - said, and the process still ends
            self.get_logger().error(f'the stop at the end could not be sent: '
                                    f'{type(error).__name__}: {error}')
        self.get_logger().info('stopped' + (f' (goal {active} aborted)' if active else '')
                               + (', the slides told to stop' if moving else ''))


def main(argv=None):
    """Entry point of ``ros2 run crossstrip_ros trajectory``."""
    announce_often()        # before rclpy starts: its last stop is acknowledged at once
    return run(TrajectoryNode, argv, NAME, SUMMARY, PARAMETERS, TOPICS)


if __name__ == '__main__':
    sys.exit(main())
