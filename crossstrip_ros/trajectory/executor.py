"""
The life of every tip goal, as a state machine driven by goals, joint states and time.

A goal is validated, solved by inverse kinematics from the measured joints, and executed as a
list of set-points: the IK solution, then the dither excursions (+A, -A per cycle), then the
solution again. Each set-point is sent once the previous one was reached and settled. Every goal
ends in exactly one terminal state: succeeded, rejected, aborted, preempted or canceled.
"""

from dataclasses import dataclass
import math

from crossstrip_ros.trajectory.dither import plan_dither
from crossstrip_ros.trajectory.goals import GoalState, GoalStatus, TipGoal
from crossstrip_ros.validation import is_finite_number

ACCEPTED, EXECUTING, SUCCEEDED = GoalState.ACCEPTED, GoalState.EXECUTING, GoalState.SUCCEEDED
REJECTED, ABORTED = GoalState.REJECTED, GoalState.ABORTED
PREEMPTED, CANCELED = GoalState.PREEMPTED, GoalState.CANCELED


@dataclass(frozen=True)
class Settings:
    """What the trajectory node is configured with (SI units)."""

    q1_limits: tuple = (-0.004, 0.004)
    q2_limits: tuple = (0.020, 0.050)
    base_frame: str = 'crossstrip_base'
    out_of_plane_tolerance: float = 0.001
    dither_enabled: bool = True
    dither_amplitude: float = 0.001
    dither_cycles: int = 5
    position_tolerance: float = 2e-6
    velocity_tolerance: float = 1e-4
    settle_time: float = 0.0
    goal_timeout: float = 60.0
    joint_states_timeout: float = 0.5
    unreachable_policy: str = 'reject'

    def __post_init__(self):
        if self.unreachable_policy not in ('reject', 'nearest'):
            raise ValueError(f"unreachable_policy must be 'reject' or 'nearest', got "
                             f'{self.unreachable_policy!r}')


@dataclass
class _Active:
    goal: TipGoal
    q1: float
    q2: float
    set_points: list
    started: float
    index: int = 0
    settled_since: float = None
    note: str = ''


class GoalExecutor:
    """
    Run tip goals one at a time; every method returns (statuses, set-point or None).

    The owner publishes the statuses on goal_status in order and sends the set-point (q1, q2)
    as a joint command.
    """

    def __init__(self, model, settings=Settings()):
        self.model = model
        self.settings = settings
        self._active = None
        self._joints = None          # (q1, q2, v1, v2, time) of the last joint state
        self._driver_ready = False
        self._driver_reason = 'no driver_state received yet (is the driver running?)'

    @property
    def driver_ready(self):
        """Return True while the driver says it is ready for motion."""
        return self._driver_ready

    @property
    def active(self):
        """Return the id of the goal being executed, or None."""
        return None if self._active is None else self._active.goal.goal_id

    # -- inputs -------------------------------------------------------------------------------

    def submit(self, goal, now):
        """Take a new goal (preempting the active one)."""
        statuses = []
        if self._active is not None:
            statuses.append(self._end(PREEMPTED, f'preempted by goal {goal.goal_id}'))
        reason = self._invalid(goal, now)
        if reason:
            statuses.append(self._status(goal, REJECTED, reason))
            return statuses, None
        q1_now, q2_now = self._joints[0], self._joints[1]
        try:
            result = self.model.inverse(goal.x, goal.z, self.settings.q1_limits,
                                        self.settings.q2_limits, current=(q1_now, q2_now))
        except Exception as error:      # noqa: B902 - a goal must end, whatever went wrong
            statuses.append(self._status(goal, REJECTED, f'inverse kinematics failed: '
                                                         f'{type(error).__name__}: {error}'))
            return statuses, None
        note = ''
        if not result.reachable:
            if self.settings.unreachable_policy == 'reject':
                statuses.append(self._status(goal, REJECTED, f'unreachable: {result.reason}'))
                return statuses, None
            note = f'unreachable; moving to the nearest point: {result.reason}'
        set_points = [(result.q1, result.q2)]
        if self.settings.dither_enabled and self.settings.dither_cycles > 0:
            plan = plan_dither(result.q1, result.q2, self.settings.dither_amplitude,
                               self.settings.dither_cycles, self.settings.q1_limits)
            set_points += [(float(a), float(b)) for a, b in plan]
        self._active = _Active(goal, result.q1, result.q2, set_points, now, note=note)
        statuses.append(self._status(goal, ACCEPTED, note))
        statuses.append(self._status(goal, EXECUTING, note, dither_cycle=0))
        return statuses, set_points[0]

    def cancel(self, now):
        """Cancel the active goal; return (statuses, None) and whether there was one."""
        if self._active is None:
            return [], None
        return [self._end(CANCELED, 'canceled by request')], None

    def on_joint_state(self, q1, q2, v1, v2, now):
        """Take a measured joint state; advance the active goal when its set-point is reached."""
        self._joints = (q1, q2, v1, v2, now)
        active = self._active
        if active is None:
            return [], None
        target = active.set_points[active.index]
        tolerance = self.settings.position_tolerance
        arrived = (abs(q1 - target[0]) <= tolerance and abs(q2 - target[1]) <= tolerance
                   and abs(v1) <= self.settings.velocity_tolerance
                   and abs(v2) <= self.settings.velocity_tolerance)
        if not arrived:
            active.settled_since = None
            return [], None
        if active.settled_since is None:
            active.settled_since = now
        if now - active.settled_since < self.settings.settle_time:
            return [], None
        active.index += 1
        active.settled_since = None
        if active.index == len(active.set_points):
            return [self._end(SUCCEEDED, active.note)], None
        statuses = []
        cycle = self._dither_cycle(active.index)
        if cycle != self._dither_cycle(active.index - 1):
            statuses.append(self._status(active.goal, EXECUTING, active.note,
                                         dither_cycle=cycle))
        return statuses, active.set_points[active.index]

    def on_driver_state(self, ready, reason, now):
        """
        Note whether the driver is ready for motion, and why not.

        A goal executing when the driver stops being ready is aborted at once with the reason;
        goals that come while it is not ready are rejected with it.
        """
        was_ready, self._driver_ready = self._driver_ready, bool(ready)
        self._driver_reason = '' if ready else reason
        if was_ready and not ready and self._active is not None:
            return [self._end(ABORTED, f'driver not ready: {reason}')], None
        return [], None

    def tick(self, now):
        """Check the active goal's timeouts."""
        active = self._active
        if active is None:
            return [], None
        if now - active.started > self.settings.goal_timeout:
            return [self._end(ABORTED, f'timeout: not done within '
                                       f'{self.settings.goal_timeout} s')], None
        last = self._joints[4] if self._joints else active.started
        if now - max(last, active.started) > self.settings.joint_states_timeout:
            return [self._end(ABORTED, f'joint states lost: none for '
                                       f'{now - max(last, active.started):.3f} s (timeout '
                                       f'{self.settings.joint_states_timeout} s)')], None
        return [], None

    # -- helpers ------------------------------------------------------------------------------

    def _invalid(self, goal, now):
        settings = self.settings
        if not all(is_finite_number(v) for v in (goal.x, goal.y, goal.z)):
            return f'goal ({goal.x}, {goal.y}, {goal.z}) is not finite'
        if goal.frame not in ('', settings.base_frame):
            return f"frame '{goal.frame}' is not '{settings.base_frame}' (or empty)"
        if abs(goal.y) > settings.out_of_plane_tolerance:
            return (f'goal is out of the bending plane: y = {goal.y} m, allowed '
                    f'+/-{settings.out_of_plane_tolerance} m')
        if not self._driver_ready:
            return f'driver not ready: {self._driver_reason}'
        if self._joints is None or now - self._joints[4] > settings.joint_states_timeout:
            return 'no current joint states from the driver'
        return ''

    def _dither_cycle(self, index):
        # Set-point 0 is the approach; 1, 2 are cycle 1 (+A, -A), 3, 4 cycle 2, ...; the last
        # (the return to the set point) still belongs to the last cycle.
        if index == 0:
            return 0
        return min((index + 1) // 2, self.settings.dither_cycles)

    def _status(self, goal, state, reason='', dither_cycle=None):
        values = {'goal_x': goal.x, 'goal_z': goal.z}
        active = self._active
        if active is not None and active.goal is goal:
            values['q1'], values['q2'] = active.q1, active.q2          # the IK solution
        elif self._joints is not None:
            values['q1'], values['q2'] = self._joints[0], self._joints[1]   # measured
        else:
            values['q1'] = values['q2'] = math.nan
        values['tip_error'] = self._tip_error(goal)
        if dither_cycle is not None:
            values['dither_cycle'] = dither_cycle
        if state in (REJECTED, ABORTED, PREEMPTED, CANCELED) and not reason:
            reason = state
        return GoalStatus(goal.goal_id, state, reason, values)

    def _tip_error(self, goal):
        if self._joints is None:
            return math.nan
        q1, q2 = self._joints[0], self._joints[1]
        try:
            x, z = self.model.tip(q1, q2)
        except ValueError:
            return math.nan
        if not all(is_finite_number(v) for v in (goal.x, goal.z)):
            return math.nan
        return float(math.hypot(x - goal.x, z - goal.z))

    def _end(self, state, reason):
        # With the goal no longer active, q1 and q2 are the measured joints.
        active, self._active = self._active, None
        return self._status(active.goal, state, reason)
