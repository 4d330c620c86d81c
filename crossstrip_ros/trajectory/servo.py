"""
Resolved-rate teleoperation of the tip: a stream of tip velocities to timed joint set-points.

Each command (a tip velocity in the base frame, x and z) becomes joint rates through the
model's Jacobian, solved by damped least squares where the Jacobian is near singular (near the
straight robot, q1 = 0, the tip cannot move along z). The stream keeps its own joints (the
set-points it has sent, from the measured joints at its start), and a reference tip that
integrates the commanded velocity; the rates correct the stream's tip toward the reference, so
the tip keeps to the commanded line and holds still under a zero twist. The rates are scaled,
all joints by one factor so the tip keeps its direction, within the driver's profile velocity
and acceleration and so that each joint can stop before its limit: the tip slows and stops at
a limit.

The rates go to the driver as a two-point timed trajectory, stamped when it was planned: the
stream's joints at time 0 (a plain set-point) and where the rates take them in
:data:`HORIZON`. The next command
replaces it; when none comes for ``servo_timeout`` the servo asks for
:data:`~crossstrip_ros.trajectory.executor.STOP` and the slides brake to a hold.
"""

from dataclasses import dataclass
import enum
import math

from crossstrip_ros.trajectory.executor import STOP
from crossstrip_ros.trajectory.tip_path import TipPath
from crossstrip_ros.validation import is_finite_number
import numpy as np

# Of the profile velocity: the driver measures a segment from its own, newer joints, so a
# reversal asks a little more of it than planned here.
SPEED_SHARE = 0.7
GAIN = 5.0                    # 1/s: the correction of the joints' tip toward the reference
LEASH = 0.5e-3                # m: the reference tip never runs further than this ahead
# ... of the tracker's tip (closed loop): the friction's play holds the tip back by more, and
# a reference dragged back by the leash loses what was commanded.
TRACKED_LEASH = 3e-3
# 1/s: the correction by the tracker's tip. When the play lets go the tip catches up with
# joints that went on to take it up, and overshoots: 5/s overshot a 2 mm move by up to 50 %,
# 2/s by up to 25 % (the tracker's latency and the drives' lag in the loop).
TRACKED_GAIN = 2.0
# m: nor the stream's joints ahead of the measured ones. The measured joints trail by up to
# 0.85 mm at 9 mm/s on the simulated drives (feedback frames come late, in bursts): a tighter
# leash pulls the stream back on a late frame, and the tip slows.
JOINT_LEASH = 2e-3
FRESH = 0.1                   # s: measured joints this recent hold the stream's joints back
SINGULAR = 0.05               # m/m: below this smallest singular value, damping
DAMPING = 0.05                # m/m: the damping at the singularity itself
# s: how far ahead each command's trajectory goes, a constant of its own: a command late by up
# to this much keeps the slides going; when the stream ends they run on this long at most,
# and the timeout's stop follows (a horizon that grew with servo_timeout ran the slides 5 s
# past a 10 s timeout). Five periods of the 100 Hz stream: a stream late by a few periods on
# a busy machine does not stop the slides between commands.
HORIZON = 0.05
REPORT_AGAIN = 1.0            # s: an ignored command's reason is said again at most this often


class ServoState(str, enum.Enum):
    """What the servo is doing: said on diagnostics at each change."""

    IDLE = 'idle'
    ACTIVE = 'active'
    LIMITED = 'limited'
    NEAR_SINGULAR = 'near singular'
    STOPPED = 'stopped by timeout'

    def __str__(self):
        return self.value


@dataclass(frozen=True)
class Twist:
    """
    A tip velocity command: linear (vx, vy, vz) m/s, angular (wx, wy, wz) rad/s.

    ``stamp`` is its header stamp (s, the ROS clock; 0: none).
    """

    frame: str
    linear: tuple
    angular: tuple = (0.0, 0.0, 0.0)
    stamp: float = 0.0


@dataclass(frozen=True)
class ServoReport:
    """A line for diagnostics: the servo's state, a level (0 OK, 1 WARN) and why."""

    state: ServoState
    level: int
    message: str
    values: dict


def damped_rates(jacobian, velocity):
    """
    Return (joint rates, smallest singular value) for a tip velocity, by damped least squares.

    Damping grows from 0 at ``SINGULAR`` to ``DAMPING`` at the singularity: away from it the
    solution is exact; near it the weak direction is given up instead of the joints racing.
    """
    u, sigma, vt = np.linalg.svd(jacobian)
    smallest = float(sigma[-1])
    damping = 0.0 if smallest >= SINGULAR else DAMPING ** 2 * (1.0 - (smallest / SINGULAR) ** 2)
    gains = sigma / (sigma ** 2 + damping)
    return vt.T @ (gains * (u.T @ velocity)), smallest


class Servo:
    """
    The tip_twist stream's state and its joint motion; no ROS.

    Every method returns (reports, motion): reports for diagnostics, and a :class:`TipPath`
    to send as a joint trajectory, :data:`STOP`, or None.
    """

    def __init__(self, model, settings):
        self.model = model
        self.settings = settings
        self.state = ServoState.IDLE
        self._reason = ''
        self._last = None             # when the last command was taken
        self._reference = None        # the tip the stream has commanded so far (x, z)
        self._joints = None           # the stream's joints: where its set-points are now
        self._rates = np.zeros(2)     # the joint rates sent last
        self._advance = np.zeros(2)   # the tip velocity the reference moves at
        self._smallest = math.nan     # the Jacobian's smallest singular value, last command
        self.feedback = 'model'       # what the tip was corrected by, last command
        self._said = {}               # a reason said this stream -> when (ignored commands)
        self.ignored = 0              # commands ignored (bad frame, not finite, refused)
        self._taken = None            # (stamp, goal id) of the last goal taken

    def reconfigure(self, settings):
        """Take new settings (limits, timeout, speed) from the next command on."""
        self.settings = settings

    @property
    def active(self):
        """Return True while a stream moves or holds the slides."""
        return self.state not in (ServoState.IDLE, ServoState.STOPPED)

    def command(self, twist, joints, not_ready, profile, now, measured=None):
        """
        Take a tip_twist command.

        ``joints`` is the last joint state (q1, q2, v1, v2, time) or None, ``not_ready`` why
        the driver cannot move ('' if it can), ``profile`` the (velocities, accelerations) the
        driver runs, ``measured`` the tracker's last tip (x, z, time taken) or None: with
        ``closed_loop`` and a fresh one, the tip is corrected toward the reference by it
        instead of by the model. A bad command is ignored (the stream's timeout runs on), a
        fast one clamped; both are said on diagnostics.
        """
        settings = self.settings
        linear, angular = tuple(twist.linear), tuple(twist.angular)
        if not all(is_finite_number(v) for v in linear + angular):
            return self._ignore('not finite', f'ignored: a command is not finite: linear '
                                f'{list(linear)}, angular {list(angular)}', now), None
        if twist.frame not in ('', settings.base_frame):
            return self._ignore('frame', f"ignored: frame '{twist.frame}' is not "
                                f"'{settings.base_frame}' (or empty)", now), None
        if self._taken is not None and 0.0 < twist.stamp < self._taken[0]:
            # Sent before the goal was taken, arrived after it: it must not preempt it.
            return self._ignore('stale', f'ignored: stamped before goal {self._taken[1]} was '
                                f'taken', now), None
        if not_ready:
            reports = self._ignore('refused', f'refused: {not_ready}', now)
            if self.active:
                reports += self._change(ServoState.IDLE, f'refused: {not_ready}')
            return reports, None
        reports = []
        if not self.active:
            self._said = {}
            self._reference = self._joints = None
            self._rates = np.zeros(2)
        if any(abs(v) > 0.0 for v in (linear[1],) + angular):
            reports += self._once('components', 'only linear x and z move the tip: linear y '
                                  'and the angular components are ignored', now, again=math.inf)
        velocity = np.array([linear[0], linear[2]])
        speed = float(np.hypot(*velocity))
        if speed > settings.servo_max_speed:
            velocity *= settings.servo_max_speed / speed
            reports += self._once('clamped', f'clamped: {speed:.4g} m/s is faster than '
                                  f'servo_max_speed {settings.servo_max_speed:g} m/s', now,
                                  again=math.inf)
        fresh = settings.closed_loop and measured is not None and \
            now - measured[2] <= settings.closed_loop_timeout
        motion, state, why = self._motion(velocity, joints, profile, now,
                                          np.array(measured[:2], dtype=float) if fresh else None)
        self._last = now
        return reports + self._change(state, why), motion

    def _motion(self, velocity, joints, profile, now, tracked):
        settings = self.settings
        measured, seen = np.array(joints[:2], dtype=float), joints[4]
        lows = np.array([settings.q1_limits[0], settings.q2_limits[0]])
        highs = np.array([settings.q1_limits[1], settings.q2_limits[1]])
        horizon = HORIZON
        dt = 0.0
        if self._joints is None:                # a new stream: from where the joints are
            self._joints = np.clip(measured, lows, highs)
            self._reference = tracked.copy() if tracked is not None else \
                np.asarray(self.model.tip(*self._joints), dtype=float)
            self.feedback = 'tip_measured' if tracked is not None else 'model'
        else:
            # No further than the last trajectory went: the slides stopped at its end.
            dt = min(now - self._last, horizon)
            self._joints = np.clip(self._joints + self._rates * dt, lows, highs)
            self._reference = self._reference + self._advance * dt
            gap = self._joints - measured
            if now - seen <= FRESH and np.abs(gap).max() > JOINT_LEASH:
                # The drives do not follow (held, refused): the stream goes on from them.
                self._joints = measured + gap * (JOINT_LEASH / np.abs(gap).max())
        q = self._joints
        if not velocity.any():
            # A zero twist holds the joints: the tracker's noise must never become motion.
            tracked = None
        # The tip corrected toward the reference: the tracker's (closed loop: the friction's
        # play and the model's error are taken up) or the model's of the stream's joints.
        tip = tracked if tracked is not None else np.asarray(self.model.tip(*q), dtype=float)
        feedback = 'tip_measured' if tracked is not None else 'model'
        if feedback != self.feedback:
            # The reference is kept in the frame of what corrects it: the tracker's tip and the
            # model's differ by the model's error. Another feedback restarts it where the tip is.
            self._reference = tip.copy()
        self.feedback = feedback
        ahead = self._reference - tip
        leash = TRACKED_LEASH if tracked is not None else LEASH
        if np.hypot(*ahead) > leash:        # held back (a limit, a singularity): not wound up
            ahead *= leash / np.hypot(*ahead)
            self._reference = tip + ahead
        wanted = velocity + (TRACKED_GAIN if tracked is not None else GAIN) * ahead
        # The correction never takes the tip past servo_max_speed: on a loaded machine the
        # drives' late feedback holds the stream's joints back (JOINT_LEASH), and the catching
        # up went 13 % past the clamp.
        if np.hypot(*wanted) > settings.servo_max_speed:
            wanted *= settings.servo_max_speed / np.hypot(*wanted)
        jacobian = self.model.tip_jacobian(*q)
        rates, smallest = damped_rates(jacobian, wanted)
        velocities, accelerations = (np.asarray(p, dtype=float) for p in profile)
        scale, why = 1.0, ''
        for i, name in enumerate(('q1', 'q2')):
            rate = abs(rates[i])
            if rate <= 0.0:
                continue
            limit = SPEED_SHARE * velocities[i]
            if rate * scale > limit:
                scale, why = limit / rate, f'{name} at its profile velocity {velocities[i]:g} m/s'
            low, high = (settings.q1_limits, settings.q2_limits)[i]
            room = max((high - q[i]) if rates[i] > 0.0 else (q[i] - low), 0.0)
            # Slow so that the joint can stop before its limit, and never aim past it.
            allowed = min(math.sqrt(2.0 * accelerations[i] * room) * SPEED_SHARE,
                          room / horizon)
            if rate * scale > allowed:
                side = 'upper' if rates[i] > 0.0 else 'lower'
                scale, why = allowed / rate, f'{name} at its {side} limit'
        rates = rates * scale
        # Within the acceleration: the change of rates, scaled as one, so the tip turns
        # along the commanded direction.
        step = max(dt, 0.01)
        change = rates - self._rates
        reach = min((accelerations[i] * step / abs(change[i]) for i in range(2)
                     if abs(change[i]) > 0.0), default=1.0)
        if reach < 1.0:
            rates = self._rates + change * reach
        self._rates = rates
        self._smallest = smallest
        commanded = float(np.hypot(*velocity))
        achieved = float(np.hypot(*(jacobian @ rates)))
        self._advance = velocity * (min(achieved / commanded, 1.0) if commanded > 0.0 else 0.0)
        target = np.clip(q + rates * horizon, lows, highs)
        path = TipPath(np.array([0.0, horizon]), np.stack((q, target)))
        if scale < 1.0 - 1e-9 and commanded > 0.0:
            return path, ServoState.LIMITED, why
        if smallest < SINGULAR and commanded > 0.0:
            return path, ServoState.NEAR_SINGULAR, (
                f"near a singular configuration (the Jacobian's smallest singular value under "
                f'{SINGULAR:g}): the tip moves slowly or not at all in one direction')
        return path, ServoState.ACTIVE, ''

    def tick(self, now):
        """Stop the slides when no command came for ``servo_timeout``."""
        if not self.active or now - self._last <= self.settings.servo_timeout:
            return [], None
        return self._change(ServoState.STOPPED, f'no tip_twist for {now - self._last:.3f} s '
                                                f'(servo_timeout {self.settings.servo_timeout:g}'
                                                f' s): the slides brake to a hold'), STOP

    def goal_taken(self, goal_id, stamp):
        """
        End the stream: a goal took the slides at ``stamp`` (s, the ROS clock).

        Commands stamped before it (in flight when it came) are ignored; it is ended by a
        command sent after it.
        """
        self._taken = (stamp, goal_id)
        return self.end(f'preempted by goal {goal_id}')

    def end(self, reason):
        """End the stream without a stop of its own (a goal takes the slides, or the driver)."""
        if not self.active:
            return []
        return self._change(ServoState.IDLE, reason)

    def on_driver_refusal(self, reason):
        """Say that the driver refused a servo set-point (it keeps what it played before)."""
        if not self.active:
            return []
        return [ServoReport(self.state, 1, f'the driver refused a set-point: {reason}',
                            self._values())]

    def _change(self, state, why):
        if state == self.state and why == self._reason:
            return []
        self.state, self._reason = state, why
        level = 0 if state in (ServoState.IDLE, ServoState.ACTIVE) else 1
        return [ServoReport(state, level, why, self._values())]

    def _values(self):
        return {'ignored_commands': self.ignored, 'q1_rate': float(self._rates[0]),
                'q2_rate': float(self._rates[1]), 'smallest_singular_value': self._smallest,
                'feedback': self.feedback}

    def _ignore(self, kind, why, now):
        self.ignored += 1
        return self._once(kind, why, now)

    def _once(self, kind, why, now, level=1, again=REPORT_AGAIN):
        """Say ``why`` once a stream, or again at most every ``again`` s (by its kind)."""
        said = self._said.get(kind)
        if said is not None and now - said < again:
            return []
        self._said[kind] = now
        return [ServoReport(self.state, level, why, self._values())]
