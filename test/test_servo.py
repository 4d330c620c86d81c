"""Resolved-rate teleoperation (the servo) without ROS: joints that play each set-point."""

import math

from crossstrip_ros.kinematics import CrossStripModel
from crossstrip_ros.trajectory import Settings
from crossstrip_ros.trajectory.executor import STOP
from crossstrip_ros.trajectory.servo import HORIZON, Servo, ServoState, SPEED_SHARE, \
    Twist
import numpy as np
import pytest

MODEL = CrossStripModel()
PROFILE = ((0.02, 0.02), (0.5, 0.5))
PERIOD = 0.01                       # s: commands at 100 Hz


class Stream:
    """A servo and joints that go linearly to each target in its time, as the driver plays it."""

    def __init__(self, q, **settings):
        self.settings = Settings(**settings)
        self.servo = Servo(MODEL, self.settings)
        self.horizon = HORIZON
        self.q = np.array(q, dtype=float)
        self.now = 0.0
        self.reports, self.targets, self.tips, self.rates = [], [], [], []
        self._from, self._target, self._since = self.q.copy(), None, 0.0

    def send(self, vx, vz, seconds, frame='', ready='', other=(0.0, 0.0, 0.0, 0.0)):
        for _ in range(int(round(seconds / PERIOD))):
            twist = Twist(frame, (vx, other[0], vz), other[1:])
            reports, motion = self.servo.command(twist, (*self.q, 0.0, 0.0, self.now), ready,
                                                 PROFILE, self.now)
            self.take(reports, motion)
            self.step()

    def take(self, reports, motion):
        self.reports += reports
        if motion is STOP:
            self._target = None
        elif motion is not None:
            # As the driver plays it: a point at time 0 (the stream's joints now), then the
            # one servo_timeout on; these joints track the set-points perfectly.
            assert list(motion.times) == [0.0, self.horizon]
            start, end = motion.joints
            assert np.abs(start - self.q).max() <= 1e-3
            self.targets.append(end.copy())
            self.rates.append((end - start) / self.horizon)
            self._from, self._target, self._since = start.copy(), end, self.now

    def step(self):
        self.now += PERIOD
        if self._target is not None:
            share = min((self.now - self._since) / self.horizon, 1.0)
            self.q = self._from + (self._target - self._from) * share
        self.tips.append(MODEL.tip(*self.q))

    def wait(self, seconds):
        for _ in range(int(round(seconds / PERIOD))):
            self.take(*self.servo.tick(self.now))
            self.step()

    def states(self):
        return [report.state for report in self.reports]


def line_error(tips, start, direction):
    """Return (largest distance from the line, distance along it at the end) in m."""
    relative = np.asarray(tips) - start
    unit = np.asarray(direction, dtype=float) / np.hypot(*direction)
    lateral = np.abs(relative[:, 0] * unit[1] - relative[:, 1] * unit[0])
    return float(lateral.max()), float(relative[-1] @ unit)


def test_the_first_command_moves_the_joints_by_the_inverse_jacobian():
    q = (0.002, 0.025)
    stream = Stream(q)
    stream.send(0.002, 0.0, PERIOD)
    # By hand: the rates solve J q' = v exactly away from a singularity; the target is where
    # they take the joints in half servo_timeout.
    rates = np.linalg.solve(MODEL.tip_jacobian(*q), [0.002, 0.0])
    assert stream.targets[0] == pytest.approx(np.array(q) + rates * 0.05, abs=1e-12)
    assert stream.states() == [ServoState.ACTIVE]


@pytest.mark.parametrize('velocity', [(0.005, 0.0), (-0.005, 0.0), (0.0, -0.002),
                                      (0.002, 0.0)])
def test_a_streamed_twist_moves_the_tip_along_its_line_at_its_speed(velocity):
    start = (0.002, 0.025)
    stream = Stream(start)
    stream.send(*velocity, 1.0)
    lateral, along = line_error(stream.tips, MODEL.tip(*start), velocity)
    assert lateral <= 1e-5
    # One servo_timeout's lag at the start, the speed after it.
    assert along == pytest.approx(math.hypot(*velocity) * 1.0, rel=0.03)
    assert stream.states() == [ServoState.ACTIVE]


def test_a_zero_twist_holds_the_tip_and_the_stream_ends_by_its_timeout():
    stream = Stream((0.002, 0.025))
    stream.send(0.005, 0.0, 0.5)
    stream.send(0.0, 0.0, 0.5)
    held = MODEL.tip(*stream.q)
    stream.send(0.0, 0.0, 0.5)
    assert np.hypot(*(MODEL.tip(*stream.q) - held)) <= 1e-6     # the last 40 nm of settling
    stream.wait(0.09)
    assert stream.servo.active
    stream.wait(0.03)                               # the 0.1 s passed: a stop, said once
    assert not stream.servo.active and stream.states()[-1] == ServoState.STOPPED
    assert stream.reports[-1].message.startswith('no tip_twist for 0.1')
    assert stream._target is None
    stream.wait(0.5)
    assert stream.states().count(ServoState.STOPPED) == 1


def test_the_tip_slows_and_stops_at_a_joint_limit_without_leaving_its_line():
    start = (0.002, 0.025)
    stream = Stream(start)
    stream.send(0.0, -0.005, 2.0)                   # q1 runs to its upper limit, 0.004
    assert ServoState.LIMITED in stream.states()
    limited = stream.reports[stream.states().index(ServoState.LIMITED)]
    assert limited.message == 'q1 at its upper limit'
    assert all(-0.004 <= t[0] <= 0.004 and 0.020 <= t[1] <= 0.050 for t in stream.targets)
    assert stream.q[0] == pytest.approx(0.004, abs=2e-5)
    lateral, _ = line_error(stream.tips, MODEL.tip(*start), (0.0, -1.0))
    assert lateral <= 1e-4
    before = stream.q.copy()
    stream.send(0.0, -0.005, 0.5)                   # at the limit: it stays
    assert np.abs(stream.q - before).max() <= 1e-6
    assert stream.states().count(ServoState.LIMITED) == 1    # said once, not per command


def test_joint_rates_stay_within_the_profile_velocity_and_acceleration():
    stream = Stream((0.002, 0.025))
    stream.send(0.0, 0.005, 1.0)                    # toward the straight robot: q2 races
    rates = np.array(stream.rates)
    assert np.abs(rates).max() <= SPEED_SHARE * 0.02 + 1e-12
    assert np.abs(rates[:, 1]).max() == pytest.approx(SPEED_SHARE * 0.02)
    # Rates change by at most the profile acceleration over a command's period.
    assert np.abs(np.diff(rates, axis=0)).max() <= 0.5 * PERIOD + 1e-12
    limited = [r for r in stream.reports if r.state == ServoState.LIMITED]
    assert limited and limited[0].message == 'q2 at its profile velocity 0.02 m/s'


def test_near_the_straight_robot_the_rates_are_damped_not_racing():
    stream = Stream((0.0, 0.035))                   # straight: the tip cannot move along z
    stream.send(0.0, -0.002, 0.2)
    assert stream.states()[0] == ServoState.NEAR_SINGULAR
    assert stream.reports[0].values['smallest_singular_value'] == pytest.approx(0.0, abs=1e-9)
    assert np.abs(np.array(stream.targets) - (0.0, 0.035)).max() <= 1e-4


def test_bad_commands_are_ignored_and_said_fast_ones_clamped():
    stream = Stream((0.002, 0.025))
    stream.send(math.nan, 0.0, 0.5)
    stream.send(0.002, 0.0, 0.5, frame='world')
    assert stream.targets == [] and stream.servo.ignored == 100
    messages = [r.message for r in stream.reports]
    # Said once, and again a second later at most, not per command.
    assert messages == ['ignored: a command is not finite: linear [nan, 0.0, 0.0], angular '
                        '[0.0, 0.0, 0.0]',
                        "ignored: frame 'world' is not 'crossstrip_base' (or empty)"]
    stream.send(0.05, 0.0, 0.5, other=(0.001, 0.0, 0.0, 0.3))
    messages = [r.message for r in stream.reports[2:]]
    assert messages[:2] == ['only linear x and z move the tip: linear y and the angular '
                            'components are ignored',
                            'clamped: 0.05 m/s is faster than servo_max_speed 0.01 m/s']
    tips = np.array(stream.tips[-20:])
    speed = np.hypot(*(tips[-1] - tips[0])) / (19 * PERIOD)
    assert speed == pytest.approx(0.01, rel=0.05)


def test_catching_up_with_drives_that_lag_never_takes_the_tip_past_servo_max_speed():
    # Drives whose feedback lags (a loaded machine): the measured joints stay at the start,
    # so the stream is held back by its joint leash and its tip falls behind the reference.
    settings = Settings()
    servo = Servo(MODEL, settings)
    start, horizon = (0.002, 0.025), HORIZON
    speeds = []
    for k in range(100):
        now = k * PERIOD
        _, motion = servo.command(Twist('', (0.05, 0.0, 0.0), (0.0, 0.0, 0.0)),
                                  (*start, 0.0, 0.0, now), '', PROFILE, now)
        begin, end = (MODEL.tip(*q) for q in motion.joints)
        speeds.append(np.hypot(*(end - begin)) / horizon)
    assert max(speeds) <= settings.servo_max_speed * (1 + 1e-6)
    assert np.median(speeds) == pytest.approx(settings.servo_max_speed, rel=0.02)


def test_a_command_while_the_driver_is_not_ready_is_refused_with_its_reason():
    stream = Stream((0.002, 0.025))
    stream.send(0.002, 0.0, 0.1, ready='driver not ready: halted; call enable or recover')
    assert stream.targets == []
    assert stream.reports[0].message == 'refused: driver not ready: halted; call enable or ' \
                                        'recover'
    stream.send(0.002, 0.0, 0.1)
    assert stream.servo.active
    stream.send(0.002, 0.0, 0.1, ready='driver not ready: faulted')
    assert stream.states()[-1] == ServoState.IDLE and not stream.servo.active


def test_a_stream_ended_by_a_goal_starts_afresh():
    stream = Stream((0.002, 0.025))
    stream.send(0.005, 0.0, 0.3)
    assert [r.message for r in stream.servo.end('preempted by goal 7.000000000')] == \
        ['preempted by goal 7.000000000']
    assert stream.servo.end('again') == []          # no stream: nothing to say
    stream.send(0.002, 0.0, 0.02)
    assert stream.states()[-1] == ServoState.ACTIVE


def test_a_command_stamped_before_a_goal_was_taken_does_not_end_it():
    stream = Stream((0.002, 0.025))
    stream.send(0.005, 0.0, 0.1)
    assert stream.servo.goal_taken('7.000000000', 100.0)[0].message == \
        'preempted by goal 7.000000000'
    twist = Twist('', (0.002, 0.0, 0.0), stamp=99.99)      # in flight when the goal came
    reports, motion = stream.servo.command(twist, (*stream.q, 0.0, 0.0, 1.0), '', PROFILE, 1.0)
    assert motion is None and not stream.servo.active
    assert reports[0].message == 'ignored: stamped before goal 7.000000000 was taken'
    later = Twist('', (0.002, 0.0, 0.0), stamp=100.01)
    assert stream.servo.command(later, (*stream.q, 0.0, 0.0, 1.0), '', PROFILE, 1.0)[1] \
        is not None


class Played(Stream):
    """Joints with a play on q2 (friction's hysteresis): the tip moves once it is taken up."""

    PLAY = 0.4e-3

    def __init__(self, q, **settings):
        super().__init__(q, **settings)
        self.q2_true = self.q[1]

    def true_tip(self):
        return MODEL.tip(self.q[0], self.q2_true)

    def step(self):
        super().step()
        self.q2_true = min(max(self.q2_true, self.q[1] - self.PLAY), self.q[1] + self.PLAY)
        self.tips[-1] = self.true_tip()

    def send_measured(self, vx, vz, seconds):
        for _ in range(int(round(seconds / PERIOD))):
            x, z = self.true_tip()
            reports, motion = self.servo.command(Twist('', (vx, 0.0, vz)),
                                                 (*self.q, 0.0, 0.0, self.now), '', PROFILE,
                                                 self.now, measured=(x, z, self.now))
            self.take(reports, motion)
            self.step()


@pytest.mark.parametrize('closed_loop', [False, True])
def test_in_closed_loop_the_tracker_takes_up_the_play_the_model_cannot_see(closed_loop):
    start = (0.002, 0.025)
    stream = Played(start, closed_loop=closed_loop)
    stream.q2_true = start[1] + Played.PLAY            # the play on the far side of +x
    begin = np.array(stream.true_tip())
    stream.send_measured(0.002, 0.0, 1.0)
    stream.send_measured(0.0, 0.0, 1.0)                 # a zero twist holds where it is
    lateral, along = line_error(stream.tips, begin, (1.0, 0.0))
    assert stream.reports[0].values['feedback'] == ('tip_measured' if closed_loop else 'model')
    if closed_loop:
        # The tip follows the commanded line and gets most of the way: the 0.4 mm of play
        # is taken up as it goes, all but the 0.2 mm the loop had not yet made up when the
        # stream stopped (a zero twist holds; it does not chase the tracker).
        assert 0.0017 < along <= 0.002 + 0.05e-3 and lateral <= 0.1e-3
    else:
        # 0.8 mm of q2 went into the play: the tip falls short by what it would have moved.
        assert along < 0.002 - 0.5e-3


@pytest.mark.parametrize('closed_loop', [False, True])
def test_a_stream_of_zero_twists_holds_the_slides_whatever_the_trackers_noise(closed_loop):
    # The tracker's noise (0.25 mm, the testbed's) must never become motion: 5 s of zero
    # twists, from rest and after a move, move the joints by less than 0.05 mm.
    rng = np.random.default_rng(3)
    for moved in (False, True):
        stream = Played((0.002, 0.030), closed_loop=closed_loop)
        if moved:
            stream.send_measured(0.002, 0.0, 0.5)
        held = stream.q.copy()
        for _ in range(int(round(5.0 / PERIOD))):
            x, z = np.asarray(stream.true_tip()) + rng.normal(0.0, 0.25e-3, 2)
            stream.take(*stream.servo.command(Twist('', (0.0, 0.0, 0.0)),
                                              (*stream.q, 0.0, 0.0, stream.now), '', PROFILE,
                                              stream.now, measured=(x, z, stream.now)))
            stream.step()
        # After a move the rates ramp down within the profile's acceleration first.
        assert np.abs(stream.q - held).max() < (0.05e-3 if not moved else 0.1e-3), \
            (moved, stream.q - held)
        settled = stream.q.copy()
        for _ in range(100):
            x, z = np.asarray(stream.true_tip()) + rng.normal(0.0, 0.25e-3, 2)
            stream.take(*stream.servo.command(Twist('', (0.0, 0.0, 0.0)),
                                              (*stream.q, 0.0, 0.0, stream.now), '', PROFILE,
                                              stream.now, measured=(x, z, stream.now)))
            stream.step()
        assert np.abs(stream.q - settled).max() < 1e-6


def test_the_horizon_is_the_servos_own_whatever_the_timeout():
    # Each command's trajectory goes HORIZON ahead: with servo_timeout 10 s the slides still
    # run on 0.05 s past the last command at most (before: half the timeout, 5 s of motion).
    stream = Stream((0.002, 0.030), servo_timeout=10.0)
    _, motion = stream.servo.command(Twist('', (0.002, 0.0, 0.0)),
                                     (*stream.q, 0.0, 0.0, 0.0), '', PROFILE, 0.0)
    assert HORIZON == 0.05 and list(motion.times) == [0.0, HORIZON]
    assert np.abs(motion.joints[1] - motion.joints[0]).max() < 0.02 * HORIZON
