"""The goal state machine with a fake clock and perfectly tracking joints."""

import math

from crossstrip_ros.kinematics import CrossStripModel
from crossstrip_ros.trajectory import goal_id_from_stamp, GoalExecutor, Settings, TERMINAL, \
    TipGoal
from crossstrip_ros.trajectory.executor import STOP, STOP_RESEND, STOP_REST_STATES, \
    STOP_TIMEOUT
from crossstrip_ros.trajectory.tip_path import TipPath
import numpy as np
import pytest

MODEL = CrossStripModel()


class Plant:
    """Joints that reach every set-point at once and a clock that advances by hand."""

    def __init__(self, driver_ready=True, **settings):
        self.executor = GoalExecutor(MODEL, Settings(**settings))
        self.now = 0.0
        if driver_ready:
            self.executor.on_driver_state(True, '', self.now)
        self.q = (0.0, 0.035)
        self.statuses = []
        self.sent = []
        self.paths = []
        self.stops = 0
        self.feed()

    def take(self, result):
        statuses, command = result
        self.statuses += statuses
        if command is STOP:
            self.stops += 1                 # the joints stop where they are
        elif isinstance(command, TipPath):  # a straight move: the joints follow it to its end
            self.paths.append(command)
            self.sent.append(tuple(float(v) for v in command.joints[-1]))
            self.q = self.sent[-1]
        elif command is not None:
            self.sent.append(command)
            self.q = command
        return statuses

    def feed(self, dt=0.01, velocity=0.0):
        self.now += dt
        return self.take(self.executor.on_joint_state(self.q[0], self.q[1], velocity, 0.0,
                                                      self.now))

    def feed_until_seen_at_rest(self, dt=0.01):
        """Feed the state where the last jump took the joints, then STOP_REST_STATES there."""
        for _ in range(1 + STOP_REST_STATES):
            self.feed(dt)

    def run(self, steps=100):
        for _ in range(steps):
            self.feed()
            self.take(self.executor.tick(self.now))
            if self.executor.active is None and self.executor.stopping is None:
                break

    def submit(self, x, z, y=0.0, frame='', goal_id='1.000000000'):
        return self.take(self.executor.submit(TipGoal(goal_id, x, y, z, frame), self.now))

    def states(self, goal_id='1.000000000'):
        return [s.state for s in self.statuses if s.goal_id == goal_id]


def test_goal_id_is_the_stamp():
    assert goal_id_from_stamp(12, 5) == '12.000000005'


def test_reachable_goal_runs_the_dither_and_succeeds():
    plant = Plant()
    goal = MODEL.tip(0.002, 0.03)
    plant.submit(*goal)
    plant.run()
    assert plant.states() == ['accepted', 'executing'] + ['executing'] * 5 + ['succeeded']
    q1 = [c[0] for c in plant.sent]
    assert q1 == pytest.approx([0.002] + [0.003, 0.001] * 5 + [0.002])
    assert all(c[1] == pytest.approx(0.03) for c in plant.sent)
    cycles = [s.values['dither_cycle'] for s in plant.statuses if s.state == 'executing']
    assert cycles == [0, 1, 2, 3, 4, 5]
    done = plant.statuses[-1]
    assert done.level == 0 and done.values['tip_error'] < 1e-12
    assert set(done.values) >= {'goal_x', 'goal_z', 'q1', 'q2', 'tip_error'}
    # A joint state every 10 ms all along: the longest wait for one was 10 ms.
    assert done.values['joint_states_gap'] == pytest.approx(0.01)


def test_dither_clipped_at_the_limit_and_disabled():
    plant = Plant()
    plant.submit(*MODEL.tip(0.0035, 0.04))
    plant.run()
    assert max(c[0] for c in plant.sent) == pytest.approx(0.004)
    plain = Plant(dither_enabled=False)
    plain.submit(*MODEL.tip(0.0035, 0.04))
    plain.run()
    assert len(plain.sent) == 1 and plain.states()[-1] == 'succeeded'


@pytest.mark.parametrize('goal, reason', [
    ({'x': math.nan, 'z': 0.07}, 'not finite'),
    ({'x': 0.0, 'z': 0.07, 'y': 0.0011}, 'out of the bending plane'),
    ({'x': 0.0, 'z': 0.07, 'frame': 'world'}, "frame 'world'"),
    ({'x': 0.03, 'z': 0.076}, 'unreachable'),
])
def test_rejected_goals(goal, reason):
    plant = Plant()
    plant.submit(**goal)
    assert plant.states() == ['rejected']
    assert reason in plant.statuses[-1].reason and plant.statuses[-1].level == 2
    assert plant.sent == []


def test_unreachable_goal_with_nearest_policy_moves_there():
    plant = Plant(unreachable_policy='nearest')
    plant.submit(0.03, 0.076)
    plant.run()
    assert plant.states()[-1] == 'succeeded'
    assert 'nearest' in plant.statuses[-1].reason
    assert plant.statuses[-1].values['tip_error'] == pytest.approx(0.0048946, abs=1e-6)


def test_new_goal_preempts():
    plant = Plant()
    plant.submit(*MODEL.tip(0.002, 0.03), goal_id='1.000000000')
    plant.feed()
    plant.submit(*MODEL.tip(-0.002, 0.04), goal_id='2.000000000')
    plant.run()
    assert plant.states('1.000000000')[-1] == 'preempted'
    assert 'preempted by goal 2.000000000' in [s.reason for s in plant.statuses
                                               if s.goal_id == '1.000000000'][-1]
    assert plant.states('2.000000000')[-1] == 'succeeded'


def test_cancel_driver_fault_timeout_and_lost_joint_states():
    plant = Plant()
    plant.submit(*MODEL.tip(0.002, 0.03))
    plant.take(plant.executor.cancel(plant.now))
    assert plant.stops == 1 and plant.states()[-1] == 'executing'    # braking first
    plant.feed_until_seen_at_rest()
    assert plant.states()[-1] == 'canceled' and plant.statuses[-1].level == 1
    plant.submit(*MODEL.tip(0.002, 0.03), goal_id='2.000000000')
    plant.take(plant.executor.on_driver_state(False, 'fault: q1: heartbeat lost', plant.now))
    assert plant.states('2.000000000')[-1] == 'aborted'
    assert plant.statuses[-1].reason == 'driver not ready: fault: q1: heartbeat lost'
    plant.submit(*MODEL.tip(0.002, 0.03), goal_id='3.000000000')
    assert plant.states('3.000000000') == ['rejected']
    assert plant.statuses[-1].reason == 'driver not ready: fault: q1: heartbeat lost'
    plant.take(plant.executor.on_driver_state(True, '', plant.now))
    plant.submit(*MODEL.tip(0.001, 0.03), goal_id='4.000000000')
    plant.now += 0.6                                 # no joint states for 0.6 s: paused
    plant.take(plant.executor.tick(plant.now))
    assert plant.states('4.000000000')[-1] == 'executing' and plant.stops == 2
    plant.now += 1.01                                # and none for the pause after it
    plant.take(plant.executor.tick(plant.now))
    assert plant.states('4.000000000')[-1] == 'aborted'
    assert plant.statuses[-1].reason.startswith('joint states lost: none for 1.610 s') and \
        plant.stops == 3
    slow = Plant(goal_timeout=0.05)
    slow.submit(*MODEL.tip(0.001, 0.03))
    slow.executor.on_joint_state(0.0, 0.035, 0.0, 0.0, slow.now + 0.04)   # not arrived
    slow.take(slow.executor.tick(slow.now + 0.06))
    assert slow.stops == 1 and slow.states()[-1] == 'executing'
    slow.feed_until_seen_at_rest(0.07)
    assert slow.states()[-1] == 'aborted' and 'timeout' in slow.statuses[-1].reason


def test_a_goal_before_the_first_driver_state_waits_then_is_rejected_with_the_reason():
    plant = Plant(driver_ready=False)
    plant.submit(*MODEL.tip(0.002, 0.03))
    assert plant.states() == [] and plant.executor.waiting == '1.000000000'
    plant.now += 0.9
    plant.take(plant.executor.tick(plant.now))
    assert plant.states() == []                      # still within ready_wait (1 s)
    plant.now += 0.2
    plant.take(plant.executor.tick(plant.now))
    assert plant.states() == ['rejected'] and plant.executor.waiting is None
    assert plant.statuses[-1].reason == ('driver not ready: no driver_state received yet (is '
                                         'the driver running?) (waited 1 s)')


def test_a_malformed_goal_before_the_first_driver_state_is_rejected_at_once():
    # No wait can mend the goal itself: its own reason, without waiting for the driver.
    for kwargs, reason in (({'frame': 'world'}, "frame 'world' is not 'crossstrip_base' "
                                                '(or empty)'),
                           ({'y': 0.01}, 'goal is out of the bending plane: y = 0.01 m, '
                                         'allowed +/-0.001 m')):
        plant = Plant(driver_ready=False)
        plant.submit(*MODEL.tip(0.002, 0.03), **kwargs)
        assert plant.states() == ['rejected'] and plant.executor.waiting is None
        assert plant.statuses[-1].reason == reason


def test_a_waiting_goal_starts_when_the_driver_says_ready_and_ends_when_it_says_not():
    plant = Plant(driver_ready=False)
    plant.submit(*MODEL.tip(0.002, 0.03))
    plant.take(plant.executor.on_driver_state(True, '', plant.now + 0.3))
    assert plant.states() == ['accepted', 'executing']
    plant.run()
    assert plant.states()[-1] == 'succeeded'
    halted = Plant(driver_ready=False)
    halted.submit(*MODEL.tip(0.002, 0.03))
    halted.take(halted.executor.on_driver_state(False, 'halted; call enable or recover',
                                                halted.now))
    assert halted.states() == ['rejected']
    assert halted.statuses[-1].reason == 'driver not ready: halted; call enable or recover'
    # Once heard, a driver that is not ready rejects goals at once.
    halted.submit(*MODEL.tip(0.002, 0.03), goal_id='2.000000000')
    assert halted.states('2.000000000') == ['rejected']


def test_a_goal_while_joint_states_are_late_waits_for_the_next_one():
    plant = Plant()
    plant.now += 0.6                                 # the last joint state is 0.6 s old
    plant.submit(*MODEL.tip(0.002, 0.03))
    assert plant.states() == []
    plant.feed()
    assert plant.states() == ['accepted', 'executing']
    plant.run()
    assert plant.states()[-1] == 'succeeded'
    late = Plant(ready_wait=0.0)                     # no wait: rejected at once
    late.now += 0.6
    late.submit(*MODEL.tip(0.002, 0.03))
    assert late.states() == ['rejected']
    assert late.statuses[-1].reason == 'no current joint states from the driver'


def test_a_waiting_goal_can_be_canceled_or_superseded():
    plant = Plant(driver_ready=False)
    plant.submit(*MODEL.tip(0.002, 0.03))
    plant.take(plant.executor.cancel(plant.now))
    assert plant.states() == ['canceled'] and plant.executor.waiting is None
    plant.submit(*MODEL.tip(0.002, 0.03), goal_id='2.000000000')
    plant.submit(*MODEL.tip(0.001, 0.03), goal_id='3.000000000')
    assert plant.states('2.000000000') == ['rejected']
    assert plant.statuses[-1].reason == ('superseded by goal 3.000000000 while waiting for '
                                         'the driver')
    assert plant.executor.waiting == '3.000000000'


def test_every_goal_gets_exactly_one_terminal_state():
    plant = Plant()
    goals = [MODEL.tip(0.001 * i, 0.03) for i in range(-3, 4)]
    for number, goal in enumerate(goals):
        plant.submit(*goal, goal_id=f'{number}.000000000')
        plant.feed()
    plant.run()
    for number in range(len(goals)):
        terminal = [s for s in plant.states(f'{number}.000000000') if s in TERMINAL]
        assert len(terminal) == 1


def test_settings_are_checked():
    with pytest.raises(ValueError, match='unreachable_policy'):
        Settings(unreachable_policy='closest')


def test_cancel_mid_move_ends_once_the_joints_are_at_rest_saying_where():
    plant = Plant()
    plant.submit(*MODEL.tip(0.002, 0.03))
    plant.take(plant.executor.cancel(plant.now))
    assert plant.stops == 1 and plant.executor.active is None
    assert plant.executor.stopping == '1.000000000'
    assert plant.executor.cancel(plant.now) == ([], None)       # already ending
    plant.feed(velocity=0.01)                                    # still braking
    assert plant.states()[-1] == 'executing'
    plant.feed(STOP_RESEND, velocity=0.005)                      # still moving: asked again
    assert plant.stops == 2
    for _ in range(STOP_REST_STATES - 1):
        plant.feed()
        assert plant.states()[-1] == 'executing'                 # at rest, not yet long
    plant.feed()
    end = plant.statuses[-1]
    assert end.state == 'canceled' and end.reason == (
        'canceled by request; stopped at q1 2.000 mm, q2 30.000 mm')
    assert plant.executor.stopping is None


def test_a_stop_ends_at_rest_by_place_not_by_a_velocity_that_reads_zero_while_moving():
    # Bunched frames can make the driver's velocity read 0 for a few states while a slide
    # brakes (seen beside busy processes): the goal ended 64 um before the slides stopped.
    plant = Plant()
    plant.submit(*MODEL.tip(0.002, 0.03))
    plant.take(plant.executor.cancel(plant.now))
    for step in range(1, 6):                        # braking, q2 14 um per state, reads v = 0
        plant.q = (0.002, 0.03 + 14e-6 * step)
        plant.feed()
        assert plant.states()[-1] == 'executing'
    for _ in range(STOP_REST_STATES):
        plant.feed()                                 # then in one place
    end = plant.statuses[-1]
    assert end.state == 'canceled' and end.reason == (
        'canceled by request; stopped at q1 2.000 mm, q2 30.070 mm')


def test_a_stop_not_seen_at_rest_ends_the_goal_after_its_timeout():
    plant = Plant()
    plant.submit(*MODEL.tip(0.002, 0.03))
    plant.take(plant.executor.cancel(plant.now))
    plant.feed(velocity=0.01)
    plant.now += STOP_TIMEOUT
    plant.take(plant.executor.tick(plant.now))
    assert plant.states()[-1] == 'canceled'
    assert f'not seen at rest within {STOP_TIMEOUT} s' in plant.statuses[-1].reason


def test_a_rejected_goal_never_disturbs_the_moving_one():
    for rejected in ((0.03, 0.076, 0.0, 'crossstrip_base'),           # unreachable
                     (math.nan, 0.07, 0.0, 'crossstrip_base'),        # not finite
                     (0.0, 0.07, 0.0, 'world')):                      # another frame
        plant = Plant()
        plant.submit(*MODEL.tip(0.002, 0.03))
        sent = list(plant.sent)
        plant.submit(rejected[0], rejected[1], rejected[2], frame=rejected[3],
                     goal_id='2.000000000')
        assert plant.states('2.000000000') == ['rejected'] and plant.stops == 0
        assert plant.states()[-1] == 'executing' and plant.sent == sent     # nothing new
        plant.run()
        assert plant.states()[-1] == 'succeeded'        # the first goal ends as it would
    moving = Plant()
    moving.submit(*MODEL.tip(0.002, 0.03))
    moving.submit(*MODEL.tip(-0.002, 0.04), goal_id='2.000000000')
    assert moving.stops == 0 and moving.states()[-1] == 'preempted'   # the new goal moves on


def test_a_goal_during_a_stop_ends_the_stopping_goal_at_once():
    plant = Plant()
    plant.submit(*MODEL.tip(0.002, 0.03))
    plant.take(plant.executor.cancel(plant.now))
    plant.submit(*MODEL.tip(-0.002, 0.04), goal_id='2.000000000')
    assert plant.states() == ['accepted', 'executing', 'canceled']
    assert plant.states('2.000000000') == ['accepted', 'executing']
    plant.run()
    assert plant.states('2.000000000')[-1] == 'succeeded'


def test_a_straight_goal_goes_as_one_timed_path_ending_at_the_solution():
    plant = Plant(tip_path='straight', dither_enabled=False)
    plant.q = (0.003, 0.040)
    plant.feed()
    x, z = MODEL.tip(0.001, 0.030)
    plant.submit(x, z)
    assert len(plant.paths) == 1
    path = plant.paths[0]
    # The start point is sent at time 0: the driver plays the path from where it was planned
    # from, not from where still moving joints have got to.
    assert path.times[0] == 0.0 and path.times[1] > 0.0
    assert tuple(path.joints[0]) == pytest.approx((0.003, 0.040), abs=1e-12)
    assert tuple(path.joints[-1]) == pytest.approx((0.001, 0.030), abs=1e-9)
    plant.run()
    end = plant.statuses[-1]
    assert end.state.value == 'succeeded' and end.values['path'] == 'straight'


def test_a_straight_goal_is_timed_by_the_profile_the_driver_says():
    # The driver refuses a trajectory faster than its profile whole: its own profile, from
    # driver_state, wins over the node's parameters (here ten times faster than the driver).
    durations = []
    for profile in (None, ((0.002, 0.002), (0.02, 0.02))):
        plant = Plant(tip_path='straight', dither_enabled=False,
                      profile_velocity=(0.02, 0.02), profile_acceleration=(0.2, 0.2))
        if profile is not None:
            plant.executor.use_driver_profile(*profile)
        plant.q = (0.003, 0.040)
        plant.feed()
        plant.submit(*MODEL.tip(0.001, 0.030))
        path = plant.paths[0]
        speeds = np.abs(np.diff(path.joints, axis=0)) / np.diff(path.times)[:, None]
        assert speeds.max() <= (profile[0][0] if profile else 0.02) * 1.0001
        durations.append(path.times[-1])
    # q2 moves 10 mm: at 0.002 m/s, 5 s at least; at 0.02 m/s about half a second.
    assert durations[0] < 1.5 and durations[1] >= 5.0


def test_a_motion_the_driver_refuses_ends_the_goal_aborted_at_rest():
    plant = Plant()
    plant.take(plant.executor.on_driver_refusals(3, 'older refusals', plant.now))
    plant.submit(*MODEL.tip(0.002, 0.03))
    assert plant.states() == ['accepted', 'executing']
    reason = 'joint_trajectory rejected: point 4 is faster than its profile_velocity'
    plant.take(plant.executor.on_driver_refusals(3, reason, plant.now))   # nothing new
    assert plant.stops == 0
    plant.take(plant.executor.on_driver_refusals(4, reason, plant.now))
    assert plant.stops == 1                       # brake to a hold, end once at rest
    plant.run()
    end = plant.statuses[-1]
    assert end.state.value == 'aborted'
    assert end.reason.startswith(f'the driver refused the motion: {reason}; stopped at q1 ')


def test_a_straight_line_out_of_reach_falls_back_or_is_rejected():
    start, goal = (-0.003, 0.022), (0.003, 0.048)
    for fallback, state in (('joint', 'succeeded'), ('reject', 'rejected')):
        plant = Plant(tip_path='straight', tip_path_fallback=fallback, dither_enabled=False)
        plant.q = start
        plant.feed()
        plant.submit(*MODEL.tip(*goal))
        plant.run()
        end = plant.statuses[-1]
        assert end.state.value == state and not plant.paths
        assert end.reason.startswith('joint move: the straight line leaves the ' if
                                     fallback == 'joint' else
                                     'no straight path: the straight line leaves the ')


def test_a_bounded_dither_says_its_amplitudes_and_moves_both_joints_together():
    plant = Plant(dither_max_sweep=0.002)
    plant.submit(*MODEL.tip(0.002, 0.035))
    plant.run()
    end = plant.statuses[-1]
    assert end.state.value == 'succeeded'
    assert 0.0 < end.values['dither_amplitude'] < 0.001
    assert end.values['dither_q2_amplitude'] != 0.0
    # The approach is a straight tip path (the default) and every dither step a timed joint
    # line: the approach, ten excursions and the return to the set point.
    assert len(plant.paths) == 12 and len(plant.sent) == 12


# -- a goal rides through a gap (Pausing) --------------------------------------------------


def test_late_joint_states_pause_the_goal_and_it_resumes_from_where_the_slides_stopped():
    plant = Plant()
    goal = MODEL.tip(0.002, 0.03)
    plant.submit(*goal)
    assert plant.paths, 'a straight move'
    plant.q = (0.0011, 0.0322)              # the slides were part way when the states stopped
    plant.now += 0.51
    plant.take(plant.executor.tick(plant.now))
    assert plant.stops == 1
    paused = plant.statuses[-1]
    assert paused.state == 'executing' and paused.values['phase'] == 'paused'
    assert paused.reason == ('paused: joint states late: none for 0.510 s (timeout 0.5 s); the '
                             'slides were told to hold')
    # Back, still braking: the stop again after STOP_RESEND, no resume while they move.
    plant.feed(velocity=0.004)
    plant.now += STOP_RESEND
    plant.feed(velocity=0.004)
    assert plant.stops == 2 and plant.executor.progress().values['phase'] == 'paused'
    before = len(plant.paths)
    for _ in range(STOP_REST_STATES):        # at rest where they stopped: resumed at the last
        plant.feed()
    resumed = plant.statuses[-1]
    assert resumed.reason.startswith('resumed after ') and resumed.reason.endswith(
        'paused (joint states late: none for 0.510 s (timeout 0.5 s)): re-planned from q1 '
        '1.100 mm, q2 32.200 mm')
    # The approach planned anew, from where the slides stand, to the goal's IK solution.
    assert len(plant.paths) == before + 1
    assert plant.paths[-1].joints[0] == pytest.approx((0.0011, 0.0322), abs=1e-12)
    assert plant.paths[-1].joints[-1] == pytest.approx((0.002, 0.03), abs=1e-9)
    plant.run(200)
    assert plant.states()[-1] == 'succeeded'
    assert plant.q == pytest.approx((0.002, 0.03), abs=1e-9)
    # The longest wait for a joint state: the gap that paused it (0.51 s, then the 10 ms step
    # of the first state back), or the one before the stop was sent again.
    assert plant.statuses[-1].values['joint_states_gap'] == pytest.approx(
        max(0.52, STOP_RESEND + 0.01))


def test_a_pause_mid_dither_resumes_the_dither_where_it_was():
    plant = Plant(tip_path='joint')
    plant.submit(*MODEL.tip(0.002, 0.03))
    for _ in range(4):                      # the approach and two excursions
        plant.feed()
    at = len(plant.sent)
    plant.now += 0.6
    plant.take(plant.executor.tick(plant.now))
    assert plant.statuses[-1].values['dither_cycle'] == 2
    # The slides arrive where the last set-point took them, then show rest there.
    for _ in range(1 + STOP_REST_STATES):
        plant.feed()
    assert plant.statuses[-1].reason.startswith('resumed after ')
    assert plant.sent[-1] == plant.sent[at - 1]      # the same set-point again
    plant.run(200)
    assert plant.states()[-1] == 'succeeded'
    dither = [s for s in plant.statuses if s.values.get('phase') == 'dithering']
    assert max(int(s.values['dither_cycle']) for s in dither) == 5


def test_a_driver_whose_state_lapsed_pauses_the_goal_and_its_return_resumes_it():
    plant = Plant(tip_path='joint')
    plant.submit(*MODEL.tip(0.002, 0.03))
    plant.take(plant.executor.on_driver_lost('driver gone: its driver_state lost liveliness',
                                             plant.now))
    assert plant.stops == 1 and plant.statuses[-1].reason == (
        'paused: driver gone: its driver_state lost liveliness; the slides were told to hold')
    plant.feed_until_seen_at_rest()          # its joint states, but not yet its state: paused
    assert plant.executor.progress().values['phase'] == 'paused'
    plant.take(plant.executor.on_driver_state(True, '', plant.now))
    plant.feed()
    assert plant.statuses[-1].reason.startswith('resumed after ')
    plant.run(200)
    assert plant.states()[-1] == 'succeeded'


def test_a_paused_goal_ends_at_once_when_the_driver_says_it_is_not_ready():
    plant = Plant()
    plant.submit(*MODEL.tip(0.002, 0.03))
    plant.take(plant.executor.on_driver_lost('driver gone', plant.now))
    plant.take(plant.executor.on_driver_state(False, 'fault: q1: heartbeat lost', plant.now))
    assert plant.states()[-1] == 'aborted'
    assert plant.statuses[-1].reason == 'driver not ready: fault: q1: heartbeat lost'


def test_a_driver_that_stays_gone_ends_the_goal_past_the_pause_with_its_reason():
    plant = Plant(joint_states_pause=0.8)
    plant.submit(*MODEL.tip(0.002, 0.03))
    plant.take(plant.executor.on_driver_lost('driver gone', plant.now))
    plant.now += 0.8
    plant.take(plant.executor.tick(plant.now))
    assert plant.states()[-1] == 'executing'
    plant.now += 0.01
    plant.take(plant.executor.tick(plant.now))
    assert plant.states()[-1] == 'aborted'
    assert plant.statuses[-1].reason == ('driver not ready: driver gone; paused 0.810 s '
                                         '(joint_states_pause 0.8 s) after driver gone; the '
                                         'slides were told to stop')


def test_no_pause_aborts_at_once_as_before():
    plant = Plant(joint_states_pause=0.0)
    plant.submit(*MODEL.tip(0.002, 0.03))
    plant.now += 0.6
    plant.take(plant.executor.tick(plant.now))
    assert plant.states()[-1] == 'aborted' and plant.stops == 1
    assert plant.statuses[-1].reason == ('joint states lost: none for 0.600 s (timeout 0.5 s); '
                                         'the slides were told to stop')


def test_a_driver_lost_while_the_tip_is_measured_ends_the_goal_at_once():
    plant = Plant(tip_path='joint', dither_enabled=False)
    plant.submit(*MODEL.tip(0.002, 0.03))
    plant.take(plant.executor.on_tip_measured(0.0, 0.0, 0.07, plant.now, plant.now))
    plant.feed()                             # arrived: measuring (a tracker was seen)
    assert plant.executor.progress().values['phase'] == 'measuring'
    plant.take(plant.executor.on_driver_lost('driver gone', plant.now))
    assert plant.states()[-1] == 'aborted' and plant.stops == 0
    assert plant.statuses[-1].reason == 'driver not ready: driver gone'


def test_a_pause_that_ends_with_the_slides_moving_ends_the_goal_at_rest():
    # Joint states back but the slides still moving past the pause: aborted once seen at rest.
    plant = Plant(joint_states_pause=0.3)
    plant.submit(*MODEL.tip(0.002, 0.03))
    plant.now += 0.6
    plant.take(plant.executor.tick(plant.now))
    for _ in range(40):                      # 0.4 s of states that move
        plant.feed(velocity=0.004)
        plant.take(plant.executor.tick(plant.now))
    assert plant.states()[-1] == 'executing' and plant.executor.stopping is not None
    plant.feed_until_seen_at_rest()
    assert plant.states()[-1] == 'aborted'
    assert 'the slides were not seen at rest; paused ' in plant.statuses[-1].reason
    assert '; stopped at q1 ' in plant.statuses[-1].reason
