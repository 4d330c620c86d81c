"""Inverse kinematics: round trips, every solution, limits, unreachable goals, bad input."""

import math

from crossstrip_ros.kinematics import CrossStripModel, REACHED_TOLERANCE
from hypothesis import assume, example, given, settings
from hypothesis import strategies as st
import numpy as np
import pytest

L = 0.078
MODEL = CrossStripModel(length=L, sheath_inner_diameter=0.004)
Q1_LIMITS = (-0.004, 0.004)
Q2_LIMITS = (0.020, 0.050)
WIDE_Q1 = (-0.016, 0.016)     # the paper's discussion: q1 reached -16 mm before failure
WIDE_Q2 = (0.006, 0.057)      # and q2 can span 6 ... 57 mm when straight


def assert_solution(result, goal, q1_limits=Q1_LIMITS, q2_limits=Q2_LIMITS):
    assert result.reachable, result.reason
    assert result.tip_error <= REACHED_TOLERANCE
    assert result.nearest is None and result.reason == ''
    assert (result.q1, result.q2) == result.solutions[0]
    for q1, q2 in result.solutions:
        assert q1_limits[0] <= q1 <= q1_limits[1] and q2_limits[0] <= q2 <= q2_limits[1]
        assert math.dist(MODEL.tip(q1, q2), goal) <= REACHED_TOLERANCE


def contains(solutions, q1, q2, tolerance=1e-7):
    return any(abs(a - q1) <= tolerance and abs(b - q2) <= tolerance for a, b in solutions)


@settings(max_examples=400, deadline=None)
@given(st.floats(*Q1_LIMITS), st.floats(*Q2_LIMITS))
def test_round_trip_over_the_joint_range(q1, q2):
    goal = MODEL.tip(q1, q2)
    result = MODEL.inverse(*goal)
    assert_solution(result, goal)
    # Away from the straight robot (where q2 stops mattering) the configuration itself is back.
    if abs(q1) >= 1e-4:
        assert contains(result.solutions, q1, q2)


@settings(max_examples=200, deadline=None)
@given(st.floats(*WIDE_Q1), st.floats(*WIDE_Q2))
def test_round_trip_with_wide_limits(q1, q2):
    goal = MODEL.tip(q1, q2)
    result = MODEL.inverse(*goal, q1_limits=WIDE_Q1, q2_limits=WIDE_Q2)
    assert_solution(result, goal, WIDE_Q1, WIDE_Q2)
    if abs(q1) >= 1e-4:
        assert contains(result.solutions, q1, q2)


@settings(max_examples=200, deadline=None)
@given(st.floats(*Q1_LIMITS).filter(lambda q1: abs(q1) > 2e-4), st.floats(0.0465, 0.0495))
@example(0.000636, 0.0491)
def test_both_solutions_near_the_fold_are_found(q1, q2):
    # For small curvature the map folds near q2 = 0.615 L = 48 mm: goals there have two
    # solutions with the same sign of q1, and their roots in kappa nearly coincide.
    goal = MODEL.tip(q1, q2)
    result = MODEL.inverse(*goal)
    assert_solution(result, goal)
    assert contains(result.solutions, q1, q2)


def test_straight_goal_keeps_the_crossover_where_it_is():
    result = MODEL.inverse(0.0, L, current=(0.001, 0.042))
    assert_solution(result, (0.0, L))
    assert (result.q1, result.q2) == (0.0, 0.042)
    result = MODEL.inverse(0.0, L)     # no current: the middle of the range
    assert (result.q1, result.q2) == (0.0, 0.035)
    # Limits whose root-search grid does not sample q1 = 0 itself.
    result = MODEL.inverse(0.0, L, q1_limits=(-0.0031, 0.0043), current=(0.0, 0.021))
    assert (result.q1, result.q2) == (0.0, 0.021)


def test_mirror_goal_mirrors_q1():
    goal = MODEL.tip(0.0025, 0.03)
    mirrored = MODEL.inverse(-goal[0], goal[1])
    assert mirrored.q1 == pytest.approx(-0.0025, abs=1e-12)
    assert mirrored.q2 == pytest.approx(0.03, abs=1e-12)


def test_the_solution_nearest_current_is_chosen():
    goal = MODEL.tip(0.002, 0.048)
    everything = MODEL.inverse(*goal).solutions
    assert len(everything) == 2
    for q1, q2 in everything:
        result = MODEL.inverse(*goal, current=(q1, q2 + 1e-4))
        assert (result.q1, result.q2) == pytest.approx((q1, q2), abs=1e-12)


@pytest.mark.parametrize('q1', Q1_LIMITS)
@pytest.mark.parametrize('q2', Q2_LIMITS)
def test_goals_at_the_corners_of_the_joint_box(q1, q2):
    goal = MODEL.tip(q1, q2)
    result = MODEL.inverse(*goal)
    assert_solution(result, goal)
    assert contains(result.solutions, q1, q2, tolerance=1e-9)


def test_degenerate_limits_fix_a_joint():
    goal = MODEL.tip(0.002, 0.031)
    result = MODEL.inverse(*goal, q1_limits=(0.002, 0.002))
    assert_solution(result, goal, (0.002, 0.002))
    assert result.q2 == pytest.approx(0.031, abs=1e-12)
    result = MODEL.inverse(*goal, q2_limits=(0.031, 0.031))
    assert result.reachable and result.q1 == pytest.approx(0.002, abs=1e-12)


def test_goal_beyond_the_straight_tip_is_unreachable():
    # z = L + 1 mm: no configuration is longer than the straight robot; the nearest reachable
    # point is its tip, 1 mm away.
    result = MODEL.inverse(0.0, L + 0.001)
    assert not result.reachable
    assert result.nearest == pytest.approx((0.0, L), abs=1e-10)
    assert result.tip_error == pytest.approx(0.001, abs=1e-12)
    assert result.solutions == ()
    assert 'outside the workspace' in result.reason and '0.001 m away' in result.reason
    assert math.dist(MODEL.tip(result.q1, result.q2), result.nearest) <= 1e-15


@pytest.mark.parametrize('x', [1e308, -1e308])
def test_a_goal_as_far_as_a_float_goes_is_that_far_away_not_inf(x):
    # The distance is 1e308 m (less the workspace's few cm, lost in the rounding).
    result = MODEL.inverse(x, 0.07)
    assert not result.reachable and result.tip_error == pytest.approx(1e308, rel=1e-12)
    assert 'is 1e+308 m away' in result.reason, result.reason


@pytest.mark.parametrize('gap', [1e-6, 1e-8])
def test_goal_just_outside_the_extreme_x(gap):
    corner = MODEL.tip(0.004, 0.05)          # the largest x of the workspace (Fig. 4)
    result = MODEL.inverse(corner[0] + gap, corner[1])
    assert not result.reachable
    assert 0.0 < result.tip_error <= gap * (1 + 1e-6)
    assert math.dist(result.nearest, corner) <= 2 * gap


def test_nearest_point_matches_a_brute_force_search():
    q1, q2 = np.linspace(*Q1_LIMITS, 801), np.linspace(*Q2_LIMITS, 601)
    samples = MODEL.tip(q1[:, None], q2[None, :]).reshape(-1, 2)
    # Grid spacing 10 um in q1 and 50 um in q2 moves the tip by at most ~3 um.
    resolution = 3e-6
    rng = np.random.default_rng(2015)
    checked = 0
    for goal in rng.uniform((-0.06, 0.04), (0.06, 0.085), size=(60, 2)):
        result = MODEL.inverse(*goal)
        if result.reachable:
            continue
        checked += 1
        brute = np.hypot(*(samples - goal).T).min()
        assert brute - resolution <= result.tip_error <= brute + 1e-12
        assert math.dist(MODEL.tip(result.q1, result.q2), goal) == pytest.approx(
            result.tip_error, abs=1e-15)
    assert checked > 20


@pytest.mark.parametrize('goal', [(1e300, -1e300), (1e200, 0.07), (-1e10, 1e10)])
def test_absurdly_far_goals_are_unreachable_not_errors(goal):
    result = MODEL.inverse(*goal)
    assert not result.reachable and result.nearest is not None
    assert result.tip_error == pytest.approx(math.dist(goal, result.nearest), rel=1e-12)
    assert result.tip_error > 0.9 * math.hypot(*goal)


@pytest.mark.parametrize('kwargs', [
    {'x': float('nan'), 'z': 0.07},
    {'x': 0.0, 'z': float('inf')},
    {'x': 'left', 'z': 0.07},
    {'x': 0.0, 'z': 0.07, 'q1_limits': (0.004, -0.004)},
    {'x': 0.0, 'z': 0.07, 'q1_limits': (float('nan'), 0.004)},
    {'x': 0.0, 'z': 0.07, 'q2_limits': (0.02, 0.09)},
    {'x': 0.0, 'z': 0.07, 'q2_limits': (0.02,)},
    {'x': 0.0, 'z': 0.07, 'current': (0.0, float('nan'))},
    {'x': 0.0, 'z': 0.07, 'current': (0.0,)},
])
def test_bad_input_raises_value_error(kwargs):
    with pytest.raises(ValueError):
        MODEL.inverse(**kwargs)


@settings(max_examples=200, deadline=None)
@given(st.floats(-0.004, 0.004).filter(lambda v: abs(v) > 1e-5), st.floats(0.020, 0.050))
# Cases that failed once, kept whatever the random draw: f flat at its root near the fold.
@example(0.000636, 0.0491)
@example(0.0002, 0.0484)
@example(-0.0011, 0.0487)
def test_root_polishing_agrees_with_brentq(q1, q2):
    # The IK's own Anderson-Bjorck regula falsi against scipy's Brent on the same bracket of f.
    from crossstrip_ros.kinematics import inverse
    from scipy.optimize import brentq
    x, z = (float(v) / MODEL.length for v in MODEL.tip(q1, q2))
    w = 1.0 - z
    rho2 = x * x + z * z
    grid = inverse._root_grid(-0.004 * 2 / 0.004, 0.004 * 2 / 0.004, w)
    values = inverse._residual_array(grid, x, w, rho2)

    def f(k):
        return inverse._residual(k, x, w, rho2)

    cells = np.flatnonzero(values[:-1] * values[1:] < 0.0)
    assume(len(cells) > 0)              # roots in pairs inside a cell (a fold) are f' work
    for i in cells.tolist():
        if f(grid[i]) * f(grid[i + 1]) >= 0.0:
            continue                        # a root on a grid point: nothing to polish
        ours = inverse._bracketed_root(f, grid[i], values[i], grid[i + 1], values[i + 1])
        theirs = brentq(f, grid[i], grid[i + 1], xtol=1e-15, rtol=4 * np.finfo(float).eps)
        # Where f is flat at its root (q1 = 0.0002, q2 = 48.4 mm: the two differ by 1.2e-12,
        # ours 3e-14 from the exact k = 0.1) both stop on f's rounding: there ours must be a
        # root to that rounding (f's terms are of order 1: a few eps), as good as Brent's or
        # within the noise floor (q1 = -1.1 mm, q2 = 48.7 mm: |f| 1.3e-17 against 6e-18).
        floor = 8.0 * np.finfo(float).eps
        assert ours == pytest.approx(theirs, abs=1e-12) or \
            abs(f(ours)) <= max(abs(f(theirs)), floor)
