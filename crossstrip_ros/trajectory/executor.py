"""
The life of every tip goal: a state machine of goals, joint states, tracker frames and time.

A goal is validated, solved by inverse kinematics from the measured joints, and executed as a
list of set-points: the IK solution, then the dither excursions (+A, -A per cycle), then the
solution again. Each set-point is sent once the previous one was reached and settled. With a
tracker (``tip_measured`` seen lately) the tip is then measured -- the mean of the next
``closed_loop_samples`` frames -- and reported; in closed loop the joints are corrected from it
(:mod:`crossstrip_ros.trajectory.closed_loop`) until the measured in-plane error is within the
tolerance. Every goal ends in exactly one terminal state: succeeded, rejected, aborted,
preempted or canceled.

A goal canceled or aborted while the slides move first stops them: the executor asks for
:data:`STOP` -- the owner sends an empty joint_trajectory, on which the driver brakes on the
profile deceleration and holds -- and the terminal state comes once the joint states show
them at rest, saying where they stopped. A new goal preempts the active one only once it is
taken (its move takes the slides on); a goal that is rejected never disturbs the one running.
"""

from dataclasses import dataclass
import math

from crossstrip_ros.trajectory.closed_loop import TipAverager
from crossstrip_ros.trajectory.correcting import Correcting
from crossstrip_ros.trajectory.driver_link import DriverLink
from crossstrip_ros.trajectory.goals import ABORTED, ACCEPTED, CANCELED, EXECUTING, PREEMPTED, \
    REJECTED, STOP, STOP_RESEND, STOP_REST_STATES, STOP_TIMEOUT, SUCCEEDED, TipGoal
from crossstrip_ros.trajectory.moves import Moves, sent
from crossstrip_ros.trajectory.pausing import Pausing
from crossstrip_ros.trajectory.settings import Settings
from crossstrip_ros.trajectory.status import StatusReports
from crossstrip_ros.validation import is_finite_number

__all__ = ['GoalExecutor', 'Settings', 'STOP', 'STOP_RESEND', 'STOP_REST_STATES',
           'STOP_TIMEOUT']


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
    measuring: bool = False        # all set-points reached; averaging tip_measured
    measure_started: float = 0.0
    virtual: tuple = None          # the goal the IK solved last (closed loop)
    iterations: int = 0            # corrections made
    best: tuple = None             # (measured error, iteration, q1, q2, tip) of the best pose
    at_limit: str = ''             # why the last correction was cut at the joint limits
    giving_up: str = ''            # going back to the best pose, to abort there with this
    measured: tuple = None         # the last averaged tip (x, y, z)
    stopping: tuple = None         # (state, reason, since, last stop sent): ending at rest
    path: str = 'joint'            # how the move went: 'straight' (a timed path) or 'joint'
    dither: tuple = (0.0, 0.0)     # the dither's q1 and q2 amplitudes used (m)
    paused: tuple = None           # (since, why, last stop sent): holding through a gap
    longest_gap: float = 0.0       # s: the longest wait for a joint state while it ran


class GoalExecutor(Correcting, DriverLink, Moves, Pausing, StatusReports):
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
        self._at_rest_count = 0      # joint states in a row with both slides at rest
        self._driver_ready = False
        self._driver_heard = False   # a driver_state has come
        self._waiting = None         # (goal, deadline): a goal waiting for the driver's state
        self._driver_reason = 'no driver_state received yet (is the driver running?)'
        self._refusals = None        # the driver's count of refused commands, once heard
        self._tracker_seen = None    # when the last tip_measured frame came
        self._averager = TipAverager(settings.closed_loop_samples, settings.closed_loop_outlier)

    def reconfigure(self, settings):
        """Take new settings; the active goal keeps its plan, the next goal uses them."""
        self.settings = settings
        since = self._averager.since       # a measurement under way starts again, same moment
        self._averager = TipAverager(settings.closed_loop_samples, settings.closed_loop_outlier)
        self._averager.since = since

    def joints_current(self, now):
        """Return True if a joint state came within ``joint_states_timeout`` of ``now``."""
        return self._joints is not None and \
            now - self._joints[4] <= self.settings.joint_states_timeout

    @property
    def active(self):
        """Return the id of the goal being executed (not yet ending), or None."""
        if self._active is None or self._active.stopping is not None:
            return None
        return self._active.goal.goal_id

    @property
    def stopping(self):
        """Return the id of the goal whose slides are braking before it ends, or None."""
        if self._active is None or self._active.stopping is None:
            return None
        return self._active.goal.goal_id

    def progress(self):
        """Return the executing status of the active goal (its phase now), or None."""
        if self._active is None or self._active.stopping is not None:
            return None
        return self._status(self._active.goal, EXECUTING, self._active.note)

    @property
    def joints(self):
        """Return the last joint state (q1, q2, v1, v2, time), or None."""
        return self._joints

    def yield_to_servo(self, now):
        """
        End the goals for a tip_twist stream: the active goal preempted, a waiting one rejected.

        No stop is asked for: the stream moves the slides from where they are.
        """
        statuses = []
        if self._waiting is not None:
            statuses.append(self._status(self._waiting[0], REJECTED,
                                         'superseded by tip_twist while waiting for the driver'))
            self._waiting = None
        if self._active is not None and self._active.stopping is not None:
            state, why = self._active.stopping[:2]
            statuses.append(self._end(state, why))           # ends as it was ending, at once
        elif self._active is not None:
            statuses.append(self._end(PREEMPTED, 'preempted by tip_twist'))
        return statuses, None

    def model_tip(self):
        """Return the model's tip (x, z) of the last measured joints (m), or None."""
        if self._joints is None:
            return None
        try:
            x, z = self.model.tip(self._joints[0], self._joints[1])
        except ValueError:
            return None
        return float(x), float(z)

    # -- inputs -------------------------------------------------------------------------------

    def submit(self, goal, now):
        """
        Take a new goal: judged first; only a goal that is taken preempts the active one.

        A goal that is rejected (malformed, unreachable, no straight path) never disturbs the
        goal that runs. One that cannot be judged yet (the driver not heard, its joint states
        late by a moment) waits a little when no goal runs.
        """
        statuses = []
        reason = self._invalid(goal, now)
        if reason and not self._malformed(goal) and self._active is None \
                and self._passing(now) and self.settings.ready_wait > 0.0:
            # Not yet heard, or its joint states late by a moment (a busy machine, DDS): the
            # goal waits a little for them, as an action server would before accepting.
            statuses += self._supersede_waiting(goal)
            self._waiting = (goal, now + self.settings.ready_wait)
            return statuses, None
        if reason:
            return [self._status(goal, REJECTED, reason)], None
        planned = self._plan(goal)
        if isinstance(planned, str):
            return [self._status(goal, REJECTED, planned)], None
        q1, q2, path, note = planned
        # Taken: the goal before it ends (its slides go on to the new goal's set-points).
        if self._active is not None and self._active.stopping is not None:
            state, why = self._active.stopping[:2]
            statuses.append(self._end(state, why))           # ends as it was ending, at once
        elif self._active is not None:
            statuses.append(self._end(PREEMPTED, f'preempted by goal {goal.goal_id}'))
        statuses += self._supersede_waiting(goal)
        set_points, amplitudes = self._dithered_set_points(q1, q2)
        self._active = _Active(goal, q1, q2, set_points, now, note=note,
                               virtual=(goal.x, goal.z),
                               path='straight' if path is not None else 'joint',
                               dither=tuple(float(a) for a in amplitudes))
        statuses.append(self._status(goal, ACCEPTED, note))
        statuses.append(self._status(goal, EXECUTING, note, dither_cycle=0))
        if path is not None and path.duration > 0.0:
            return statuses, sent(path)
        return statuses, set_points[0]

    def judge(self, goal, now):
        """
        Return why ``goal`` would be rejected now ('' if it would be taken, or wait).

        Changes nothing: an action server asks this before it accepts a goal.
        """
        reason = self._invalid(goal, now)
        if reason:
            if not self._malformed(goal) and self._active is None and self._passing(now) \
                    and self.settings.ready_wait > 0.0:
                return ''                                    # it would wait
            return reason
        planned = self._plan(goal)
        return planned if isinstance(planned, str) else ''

    def rejected(self, goal, reason):
        """Return the rejection of a goal judged and not taken (an action server's refusal)."""
        return [self._status(goal, REJECTED, reason)], None

    def _supersede_waiting(self, goal):
        if self._waiting is None:
            return []
        waiting, self._waiting = self._waiting[0], None
        return [self._status(waiting, REJECTED, f'superseded by goal {goal.goal_id} while '
                                                f'waiting for the driver')]

    def _plan(self, goal):
        """
        Return (q1, q2, straight path or None, note) for a valid goal, or why it is rejected.

        The inverse kinematics from the measured joints, the unreachable policy, the straight
        tip path (or its fallback).
        """
        q1_now, q2_now = self._joints[0], self._joints[1]
        try:
            result = self.model.inverse(goal.x, goal.z, self.settings.q1_limits,
                                        self.settings.q2_limits, current=(q1_now, q2_now))
        except Exception as error:      # noqa: B902 - a goal must end, whatever went wrong
            return f'inverse kinematics failed: {type(error).__name__}: {error}'
        note = ''
        if not result.reachable:
            if self.settings.unreachable_policy == 'reject':
                return f'unreachable: {result.reason}'
            note = f'unreachable; moving to the nearest point: {result.reason}'
        q1, q2, path = result.q1, result.q2, None
        if self.settings.tip_path == 'straight':
            path = self._straight(goal, (q1_now, q2_now), (q1, q2))
            if path.reason and self.settings.tip_path_fallback == 'reject':
                return f'no straight path: {path.reason}'
            if path.reason:
                note = '; '.join(n for n in (note, f'joint move: {path.reason}') if n)
                path = None
            else:
                q1, q2 = (float(v) for v in path.joints[-1])   # the branch it followed
        return q1, q2, path, note

    def _passing(self, now):
        """Return True if goals are refused only for a reason that passes by itself."""
        if not self._driver_heard:
            return True
        return self._driver_ready and not self.joints_current(now)

    def _retry_waiting(self, now):
        """Take the waiting goal once the driver is heard and current; reject it when late."""
        if self._waiting is None:
            return [], None
        goal, deadline = self._waiting
        if self._passing(now) and now < deadline:
            return [], None
        self._waiting = None
        if self._passing(now):
            return [self._status(goal, REJECTED, self._invalid(goal, now) + f' (waited '
                                 f'{self.settings.ready_wait:g} s)')], None
        return self.submit(goal, now)

    @property
    def waiting(self):
        """Return the id of the goal waiting for the driver's state, or None."""
        return None if self._waiting is None else self._waiting[0].goal_id

    def cancel(self, now):
        """Cancel the active goal: the slides brake to a hold, the goal ends at rest."""
        if self._waiting is not None:
            goal, self._waiting = self._waiting[0], None
            return [self._status(goal, CANCELED, 'canceled while waiting for the driver')], None
        if self._active is None or self._active.stopping is not None:
            return [], None
        return self._stop(CANCELED, 'canceled by request', now)

    def abort(self, reason, now=None):
        """
        Abort the active goal now (e.g. at shutdown): a stop is sent, the goal ends at once.

        Returns (statuses, STOP or None).
        """
        if self._active is None:
            return [], None
        moving = self._active.stopping is None and not self._at_rest()
        return [self._end(ABORTED, reason)], STOP if moving else None

    def _at_rest(self):
        """Return True if the last joint state shows both slides at rest (or none came)."""
        return self._joints is None or self._at_rest_count > 0

    def _shows_rest(self, joints):
        """
        Return True if ``joints`` show both slides at rest: slow, and where the last state was.

        The velocity alone is not enough: frames bunched by a busy bus can read as a stop
        while a slide moves, and a moving slide is never twice at the same place.
        """
        velocity_limit = self.settings.velocity_tolerance
        if abs(joints[2]) > velocity_limit or abs(joints[3]) > velocity_limit:
            return False
        last, limit = self._joints, self.settings.position_tolerance
        return last is not None and abs(joints[0] - last[0]) <= limit \
            and abs(joints[1] - last[1]) <= limit

    def _stop(self, state, reason, now):
        """End the active goal in ``state``: at once if nothing moves, else once at rest."""
        active = self._active
        if active.measuring or active.index >= len(active.set_points):
            return [self._end(state, reason)], None          # at rest, being measured
        active.stopping = (state, reason, now, now)
        return [], STOP

    def _stopped(self, now):
        """End the goal: the slides are at rest after a stop (or were not seen so in time)."""
        state, reason, since, _ = self._active.stopping
        q1, q2 = self._joints[:2] if self._joints else (math.nan, math.nan)
        where = f'stopped at q1 {q1 * 1e3:.3f} mm, q2 {q2 * 1e3:.3f} mm'
        if now - since > STOP_TIMEOUT:
            where = f'not seen at rest within {STOP_TIMEOUT} s of the stop; last at q1 ' \
                    f'{q1 * 1e3:.3f} mm, q2 {q2 * 1e3:.3f} mm'
        return [self._end(state, f'{reason}; {where}')], None

    def on_joint_state(self, q1, q2, v1, v2, now):
        """Take a measured joint state; advance the active goal when its set-point is reached."""
        joints = (q1, q2, v1, v2, now)
        self._at_rest_count = self._at_rest_count + 1 if self._shows_rest(joints) else 0
        if self._active is not None:
            last = max(self._joints[4] if self._joints else 0.0, self._active.started)
            self._active.longest_gap = max(self._active.longest_gap, now - last)
        self._joints = joints
        if self._waiting is not None:
            return self._retry_waiting(now)
        active = self._active
        if active is not None and active.stopping is not None:
            if self._at_rest_count >= STOP_REST_STATES:
                return self._stopped(now)
            if now - active.stopping[3] > STOP_RESEND:
                active.stopping = active.stopping[:3] + (now,)
                return [], STOP                  # still moving: ask again
            return [], None
        if active is not None and active.paused is not None:
            return self._paused_joint_state(now)
        if active is None or active.measuring:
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
            return self._arrived(now)
        statuses = []
        cycle = self._dither_cycle(active.index)
        # A new dither cycle is news; a correction's approach from below is no dither.
        if not active.iterations and cycle != self._dither_cycle(active.index - 1):
            statuses.append(self._status(active.goal, EXECUTING, active.note,
                                         dither_cycle=cycle))
        return statuses, self._dither_step(active)

    def on_tip_measured(self, x, y, z, taken, now):
        """
        Take a tracker frame: the tip (m, base frame) acquired at ``taken`` (this clock).

        While the active goal is being measured, it counts toward the average; when the
        average is complete, the goal succeeds (open loop, or within the tolerance) or is
        corrected (closed loop).
        """
        self._tracker_seen = now
        active = self._active
        if active is None or not active.measuring:
            return [], None
        self._averager.add(taken, (x, y, z))
        mean = self._averager.mean()
        if mean is None:
            return [], None
        return self._measured(tuple(float(v) for v in mean), now)

    def tick(self, now):
        """Check the active goal's timeouts (and the waiting goal's)."""
        if self._waiting is not None:
            return self._retry_waiting(now)
        active = self._active
        if active is None:
            return [], None
        if active.stopping is not None:
            if now - active.stopping[2] > STOP_TIMEOUT:
                return self._stopped(now)
            return [], None
        if now - active.started > self.settings.goal_timeout:
            return self._stop(ABORTED, f'timeout: not done within '
                                       f'{self.settings.goal_timeout} s', now)
        if active.paused is not None:
            return self._paused_tick(now)
        if active.measuring:
            last_frame = max(self._tracker_seen or 0.0, active.measure_started)
            if now - last_frame > self.settings.closed_loop_timeout:
                stale = (f'no fresh tip_measured for {now - last_frame:.2f} s (timeout '
                         f'{self.settings.closed_loop_timeout} s): is the tracker running?')
                if self.settings.closed_loop:
                    return [self._end(ABORTED, stale)], None
                # Open loop does not need the tracker: success, without a measurement.
                return [self._end(SUCCEEDED, active.note)], None
            return [], None
        last = self._joints[4] if self._joints else active.started
        gap = now - max(last, active.started)
        if gap > self.settings.joint_states_timeout:
            # Hold, and wait a little longer for them (Pausing); with no pause, end at once.
            late = (f'joint states late: none for {gap:.3f} s (timeout '
                    f'{self.settings.joint_states_timeout} s)')
            return self._pause_or_abort(late, f'joint states lost: none for {gap:.3f} s '
                                              f'(timeout {self.settings.joint_states_timeout} '
                                              f's); the slides were told to stop', now)
        return [], None

    # -- helpers ------------------------------------------------------------------------------

    def _invalid(self, goal, now):
        return self._malformed(goal) or self._not_ready(now)

    def _malformed(self, goal):
        """Return what is wrong with the goal itself ('' if nothing): no wait can mend it."""
        settings = self.settings
        if not all(is_finite_number(v) for v in (goal.x, goal.y, goal.z)):
            return f'goal ({goal.x}, {goal.y}, {goal.z}) is not finite'
        if goal.frame not in ('', settings.base_frame):
            return f"frame '{goal.frame}' is not '{settings.base_frame}' (or empty)"
        if abs(goal.y) > settings.out_of_plane_tolerance:
            return (f'goal is out of the bending plane: y = {goal.y} m, allowed '
                    f'+/-{settings.out_of_plane_tolerance} m')
        return ''

    def _end(self, state, reason):
        # The terminal status carries the measurement; q1 and q2 are the measured joints.
        active = self._active
        status = self._status(active.goal, state, reason)
        status.values['joint_states_gap'] = active.longest_gap
        self._active = None
        if self._joints is not None:
            status.values['q1'], status.values['q2'] = self._joints[0], self._joints[1]
        return status
