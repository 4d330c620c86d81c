"""
The driver node's commands: joint_command and joint_trajectory, checked, streamed, stopped.

A joint command is a set-point now; a trajectory is played by the control cycle, each point at
its time; an empty trajectory stops any motion on the profile deceleration. A rejected command
leaves everything else running and shows on diagnostics. :class:`Commands` is a part of
:class:`DriverNode`.
"""

import time

from crossstrip_ros.driver.commands import ended_in_the_past, parse_joint_command, \
    parse_trajectory, segment_speed_violation, TrajectoryPlayer
from crossstrip_ros.driver.state import DriverState

# Control cycles' worth of a trajectory's time played at most per cycle: a cycle late by up to
# a period plays in full; a longer stall delays the rest (the set-points never jump).
LATE_CYCLES = 2.0


def _seconds(stamp):
    return stamp.sec + stamp.nanosec * 1e-9


class Commands:
    """
    The commands of the driver node (a part of DriverNode).

    The subscriptions are in a callback group of their own, which nothing that waits shares:
    a message is checked where it arrives and handed to the control cycle, stops ahead of
    everything (an empty trajectory wakes the cycle at once).
    """

    def _reject(self, what, reason):
        """Log a rejected command and show it on diagnostics at once (the cycle's thread)."""
        self._rejections += 1
        self._last_rejection = f'{what} rejected: {reason}'
        self._log('warning', self._last_rejection)
        self._publish_diagnostics()

    def _rejected(self, what, reason):
        """Hand a rejection found where a message arrived to the cycle (any thread)."""
        self._requests.post(lambda: self._reject(what, reason))

    def _on_joint_command(self, msg):
        try:
            positions = parse_joint_command(msg.name, msg.position, self._joints)
        except ValueError as error:
            self._rejected('joint_command', error)
            return
        self._requests.post(lambda: self._move(positions))

    def _move(self, positions):
        if self._refusal():
            self._reject('joint_command', f'motion refused: {self._refusal()}')
            return
        self._trajectory = None
        accepted, reason = self.master.move(positions)
        if not accepted:
            self._reject('joint_command', reason)

    def _on_trajectory(self, msg):
        if not msg.points:
            self._requests.post(self._stop_motion, first=True)
            return
        points = [(point.positions, _seconds(point.time_from_start)) for point in msg.points]
        try:
            plan = parse_trajectory(msg.joint_names, points, self._joints)
        except ValueError as error:
            self._rejected('joint_trajectory', error)
            return
        # As joint_trajectory_controller takes it: stamped 0, it starts now; one that ended
        # in the past is refused; one stamped in the future waits for its time.
        start_time = time.monotonic()
        stamp, now = _seconds(msg.header.stamp), self.get_clock().now().nanoseconds * 1e-9
        reason = ended_in_the_past(plan, stamp, now)
        if reason:
            self._rejected('joint_trajectory', reason)
            return
        if stamp > 0.0:
            start_time += stamp - now
        self._requests.post(lambda: self._play(plan, start_time))

    def _play(self, plan, start_time):
        """Check a parsed trajectory against the driver's state and limits, then play it."""
        if self._refusal():
            self._reject('joint_trajectory', f'motion refused: {self._refusal()}')
            return
        for _, target in plan:
            reason = self.master.check(target)
            if reason:
                self._reject('joint_trajectory', reason)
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
        decelerations = dict(zip(self.master.joints, self.values['profile_deceleration']))
        self._trajectory = TrajectoryPlayer(plan, start_time, start,
                                            lead=self._trajectory_lead(),
                                            decelerations=decelerations,
                                            max_step=LATE_CYCLES / self.values['state_rate'])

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
        self._trajectory = None
        if self.master is None or self.master.state is not DriverState.READY:
            return
        accepted, message = self.master.stop_motion()
        if accepted:
            self._log('info', f'joint_trajectory empty: {message}')
        else:
            self._reject('joint_trajectory', f'stop failed: {message}')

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
