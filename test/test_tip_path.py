"""Straight-line tip paths and the bounded dither sweep, without ROS."""

import math

from crossstrip_ros.kinematics import CrossStripModel
from crossstrip_ros.trajectory.dither import bounded_excursion, plan_dither
from crossstrip_ros.trajectory.tip_path import deviation, joint_line, joint_move_time, \
    plan_straight, VELOCITY_MARGIN
import numpy as np
import pytest

MODEL = CrossStripModel()
Q1_LIMITS, Q2_LIMITS = (-0.004, 0.004), (0.020, 0.050)
VELOCITY, ACCELERATION = (0.01, 0.01), (0.1, 0.1)
# Goal pairs whose straight segment stays inside the workspace on one branch.
PAIRS = [((0.003, 0.040), (0.001, 0.030)), ((-0.002, 0.045), (-0.0035, 0.028)),
         ((0.0015, 0.025), (0.0035, 0.040))]


def tip(q):
    return tuple(float(v) for v in MODEL.tip(*q))


@pytest.mark.parametrize('start, end', PAIRS)
def test_the_planned_tip_stays_on_the_segment_and_ends_at_the_goal(start, end):
    path = plan_straight(MODEL, start, tip(end), Q1_LIMITS, Q2_LIMITS, VELOCITY, ACCELERATION)
    assert path.reason == ''
    assert tuple(path.joints[0]) == start and path.times[0] == 0.0
    assert np.abs(path.joints[-1] - end).max() <= 1e-9
    # Every planned point's model tip on the line from the start's tip to the goal.
    assert deviation(MODEL, path.joints, tip(start), tip(end)) <= 1e-9
    # Between points the driver interpolates the joints linearly: midpoints stay close too.
    middles = 0.5 * (path.joints[1:] + path.joints[:-1])
    assert deviation(MODEL, middles, tip(start), tip(end)) <= 1e-5


@pytest.mark.parametrize('start, end', PAIRS)
def test_the_joints_keep_within_their_velocity_and_acceleration_limits(start, end):
    path = plan_straight(MODEL, start, tip(end), Q1_LIMITS, Q2_LIMITS, VELOCITY, ACCELERATION)
    dt = np.diff(path.times)
    assert np.all(dt > 0.0)
    # As the driver plays it: linear between points, so each segment at a constant speed.
    speeds = np.diff(path.joints, axis=0) / dt[:, None]
    assert np.abs(speeds).max() <= VELOCITY_MARGIN * VELOCITY[0] * (1 + 1e-9)
    # The change of speed from one segment's middle to the next one's.
    accelerations = np.diff(speeds, axis=0) / (0.5 * (dt[1:] + dt[:-1]))[:, None]
    assert np.abs(accelerations).max() <= ACCELERATION[0] * (1 + 1e-6)
    # From rest and to rest: the first and last segments no faster than a ramp allows.
    for segment, span in ((speeds[0], dt[0]), (speeds[-1], dt[-1])):
        assert np.abs(segment).max() <= ACCELERATION[0] * span * (1 + 1e-6)


def test_with_no_acceleration_limit_the_path_takes_its_joint_time_at_the_margin():
    start, end = PAIRS[0]
    path = plan_straight(MODEL, start, tip(end), Q1_LIMITS, Q2_LIMITS, VELOCITY, (1e9, 1e9))
    # "Joint time": each step as long as its slowest joint needs at the velocity limit;
    # the first and last steps ramp from and to rest (at most one step's time more each).
    steps = np.max(np.abs(np.diff(path.joints, axis=0)) / np.array(VELOCITY), axis=1)
    least = steps.sum() / VELOCITY_MARGIN
    assert least <= path.duration <= least + (steps[0] + steps[-1]) / VELOCITY_MARGIN + 1e-9


def test_joint_move_time_is_the_slower_joints_trapezoid():
    # 10 mm at 0.01 m/s, 0.1 m/s^2: 0.1 s up, 0.9 s at speed, 0.1 s down = 1.1 s.
    assert joint_move_time((0.0, 0.030), (0.002, 0.040), VELOCITY, ACCELERATION) == \
        pytest.approx(1.1)
    # 1 mm never reaches the speed: 2 sqrt(d / a) = 0.2 s.
    assert joint_move_time((0.0, 0.030), (0.001, 0.030), VELOCITY, ACCELERATION) == \
        pytest.approx(0.2)


def test_a_segment_out_of_the_workspace_or_off_the_branch_is_refused_with_where():
    start, end = (-0.003, 0.022), (0.003, 0.048)
    path = plan_straight(MODEL, start, tip(end), Q1_LIMITS, Q2_LIMITS, VELOCITY, ACCELERATION)
    assert path.reason.startswith('the straight line leaves the joint limits') or \
        path.reason.startswith('the straight line leaves the workspace')
    assert '(x=' in path.reason and len(path.times) == 0 and path.duration == 0.0


def test_the_start_itself_needs_no_motion():
    start = (0.002, 0.035)
    path = plan_straight(MODEL, start, tip(start), Q1_LIMITS, Q2_LIMITS, VELOCITY, ACCELERATION)
    assert path.reason == '' and path.duration == pytest.approx(0.0, abs=1e-6)


def test_an_unbounded_dither_is_the_papers():
    a1, a2, sweep = bounded_excursion(MODEL, 0.002, 0.035, 0.001, 0.0, Q1_LIMITS, Q2_LIMITS)
    assert (a1, a2) == (0.001, 0.0)
    # +/-1 mm of q1 at (2, 35) mm: the tip moves by |dtip/dq1| ~ 7.6 mm per mm.
    assert sweep == pytest.approx(0.0076, abs=5e-4)


@pytest.mark.parametrize('q1, q2', [(-0.0035, 0.022), (0.002, 0.035), (0.0005, 0.048),
                                    (-0.002, 0.048)])
@pytest.mark.parametrize('bound', [0.004, 0.002, 0.001])
def test_a_bounded_dither_keeps_every_excursion_within_the_bound(q1, q2, bound):
    a1, a2, sweep = bounded_excursion(MODEL, q1, q2, 0.001, bound, Q1_LIMITS, Q2_LIMITS)
    assert 0.0 < a1 <= 0.001 and sweep <= bound * (1 + 1e-9)
    plan = plan_dither(q1, q2, a1, 5, Q1_LIMITS, q2_amplitude=a2, q2_limits=Q2_LIMITS)
    goal = np.array(MODEL.tip(q1, q2))
    tips = np.array(MODEL.tip(plan[:, 0], plan[:, 1]))
    assert np.hypot(*(tips - goal).T).max() <= bound * (1 + 1e-9)
    assert tuple(plan[-1]) == (q1, q2)
    assert np.all((Q2_LIMITS[0] <= plan[:, 1]) & (plan[:, 1] <= Q2_LIMITS[1]))


def test_moving_q2_with_q1_keeps_more_of_the_q1_amplitude():
    # Where the tip is most sensitive to q1 (long section 1) the coupled q2 motion lets
    # q1 dither farther for the same sweep than q1 alone would.
    q1, q2, bound = 0.002, 0.035, 0.002
    a1, a2, _ = bounded_excursion(MODEL, q1, q2, 0.001, bound, Q1_LIMITS, Q2_LIMITS)
    alone = bound / math.hypot(*np.asarray(MODEL.tip_jacobian(q1, q2))[:, 0])
    assert a2 != 0.0 and a1 > 2.0 * alone


def test_from_the_straight_robot_q2_first_takes_up_the_branch_then_the_tip_moves():
    # Straight (q1 = 0, after homing) the tip is (0, L) whatever q2: the segment leaves on a
    # branch with a q2 of its own, which q2 takes up first while the tip stands still.
    start, end = (0.0, 0.035), (0.002, 0.030)
    path = plan_straight(MODEL, start, tip(end), Q1_LIMITS, Q2_LIMITS, VELOCITY, ACCELERATION)
    assert path.reason == ''
    assert path.joints[1][0] == 0.0 and abs(path.joints[1][1] - 0.035) > 1e-3
    assert tip(path.joints[1]) == pytest.approx(tip(start), abs=1e-12)
    assert deviation(MODEL, path.joints, tip(start), tip(end)) <= 1e-9
    assert np.abs(path.joints[-1] - end).max() <= 1e-9


def test_a_joint_line_of_rounding_only_is_no_motion_and_every_line_is_timed_in_nanoseconds():
    # Found on the testbed: a bounded dither's last step at the q1 limit went from q2 0.02 to
    # 0.020000000000000007 m; timed, its 11 points all fell on 0 ns and the driver refused it.
    assert joint_line((-0.004, 0.02), (-0.004, 0.020000000000000007), (0.005, 0.005),
                      (0.5, 0.5)).duration == 0.0
    line = joint_line((-0.004, 0.02), (-0.0038, 0.02), (0.005, 0.005), (0.5, 0.5))
    nanoseconds = np.round(line.times * 1e9).astype(int)
    assert nanoseconds[0] == 0 and np.all(np.diff(nanoseconds) > 0)
