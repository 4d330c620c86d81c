"""The closed loop: in the goal executor on physical plants (no ROS), and through the testbed."""

from crossstrip_ros.kinematics import CrossStripModel
from crossstrip_ros.plant import PlantParameters
from crossstrip_ros.trajectory import Settings, TipGoal
from crossstrip_ros.trajectory.closed_loop import approach_from_below, limit_step, retarget, \
    TipAverager
from crossstrip_ros.trajectory.goals import GoalState
from crossstrip_ros.trajectory.tip_path import TipPath
from crossstrip_testing import values, wait_terminal
from crossstrip_testing.plant_loop import FRAME, PlantLoop, reachable_goals
import numpy as np
import pytest

MODEL = CrossStripModel()
CLOSED = Settings(closed_loop=True)


def test_averager_drops_outliers_and_counts_only_fresh_frames():
    averager = TipAverager(3, 0.002)
    averager.start(10.0)
    assert not averager.add(9.99, (1.0, 0.0, 0.0))          # taken before the start
    for point in ((0.0, 0.0, 0.07), (0.0001, 0.0, 0.07), (0.05, 0.0, 0.07)):
        assert averager.add(10.0, point)
    assert averager.mean() is None and averager.outliers == 1
    averager.add(10.1, (0.0002, 0.0, 0.07))
    assert averager.mean() == pytest.approx((0.0001, 0.0, 0.07))


def test_retarget_and_approach_from_below():
    assert retarget((0.01, 0.07), (0.01, 0.07), (0.011, 0.0, 0.0695)) == \
        pytest.approx((0.009, 0.0705))
    limits = ((-0.004, 0.004), (0.020, 0.050))
    assert np.allclose(approach_from_below(0.002, 0.03, 0.001, *limits),
                       [(0.001, 0.029), (0.002, 0.03)])
    assert approach_from_below(-0.0035, 0.0205, 0.001, *limits) == [
        (-0.004, 0.020), (-0.0035, 0.0205)]
    assert approach_from_below(-0.004, 0.020, 0.001, *limits) == [(-0.004, 0.020)]
    # A bounded dither's excursion: q2 may move against q1 (the direction that moves the tip
    # least), within the q2 limits.
    assert np.allclose(approach_from_below(0.002, 0.03, 0.0004, *limits, q2_amplitude=-0.0007),
                       [(0.0016, 0.0307), (0.002, 0.03)])
    assert np.allclose(approach_from_below(0.002, 0.0498, 0.0004, *limits,
                                           q2_amplitude=-0.0007),
                       [(0.0016, 0.05), (0.002, 0.0498)])


def test_limit_step_bounds_each_joint_and_keeps_the_direction():
    assert limit_step((0.0, 0.03), (0.003, 0.031)) == pytest.approx((0.001, 0.03 + 0.001 / 3))
    assert limit_step((0.0, 0.03), (0.0005, 0.02)) == pytest.approx((0.00025, 0.025))
    assert limit_step((0.001, 0.03), (0.001, 0.03)) == (0.001, 0.03)     # no step at all
    assert limit_step((0.001, 0.03), (0.0015, 0.03)) == pytest.approx((0.0015, 0.03))


@pytest.mark.parametrize('plant', [
    PlantParameters(),
    PlantParameters(friction_thresholds=(0.00003, 0.00007, 0.00013)),   # twice the friction
    PlantParameters(strip_offset=0.0050),                                  # 25 % off in d
    PlantParameters(base_rotation=-0.03, q2_offset=0.0005),
], ids=['default', 'more-friction', 'strip-offset', 'base-rotation'])
def test_closed_loop_converges_on_plants_it_was_not_tuned_for(plant):
    bench = PlantLoop(plant=plant)
    open_bench = PlantLoop(Settings(), plant=plant)
    errors, open_errors, iterations = [], [], []
    for x, z in reachable_goals(12, plant):
        end = bench.run(x, z)
        assert end.state is GoalState.SUCCEEDED, end.reason
        assert end.values['measured_error'] <= CLOSED.closed_loop_tolerance
        errors.append(bench.true_error(x, z))
        iterations.append(end.values['iterations'])
        assert open_bench.run(x, z).state is GoalState.SUCCEEDED
        open_errors.append(open_bench.true_error(x, z))
    errors = np.array(errors)
    assert errors.mean() <= 0.3e-3 and errors.max() <= 0.5e-3, errors
    assert np.mean(open_errors) > 1.0e-3          # the loop had something to correct
    assert max(iterations) <= CLOSED.closed_loop_iterations


def test_a_closed_loop_goal_says_its_phase_and_correction_number_while_executing():
    bench = PlantLoop()                                   # closed loop, the physical plant
    x, z = MODEL.tip(0.002, 0.03)
    end = bench.run(x, z)
    assert end.state is GoalState.SUCCEEDED and end.values['iterations'] >= 1
    executing = [s.values for s in bench.statuses if s.state is GoalState.EXECUTING]
    phases = [(v['phase'], v['dither_cycle'], v['iterations']) for v in executing]
    # The approach, five dither cycles, then measuring and one correction after another.
    assert phases[:7] == [('approaching', 0, 0)] + [('dithering', c, 0) for c in range(1, 6)] \
        + [('measuring', 5, 0)]
    after = phases[7:]
    assert after == [step for n in range(1, end.values['iterations'] + 1)
                     for step in (('correcting', 5, n), ('measuring', 5, n))]


def test_open_loop_with_a_tracker_reports_the_measured_error():
    bench = PlantLoop(Settings())
    x, z = MODEL.tip(0.002, 0.03)
    end = bench.run(x, z)
    assert end.state is GoalState.SUCCEEDED and 'iterations' not in end.values
    tip = bench.robot.tip()
    # The measured error is the tracked (noisy, averaged) one: within 0.2 mm of the truth.
    assert end.values['measured_error'] == pytest.approx(bench.true_error(x, z), abs=2e-4)
    assert end.values['out_of_plane'] == pytest.approx(tip[1], abs=2e-4)


def test_without_a_tracker_open_loop_succeeds_and_closed_loop_aborts_naming_the_topic():
    x, z = MODEL.tip(0.002, 0.03)
    open_end = PlantLoop(Settings()).run(x, z, frames=False)
    assert open_end.state is GoalState.SUCCEEDED and 'measured_error' not in open_end.values
    closed_end = PlantLoop().run(x, z, frames=False)
    assert closed_end.state is GoalState.ABORTED
    assert 'no fresh tip_measured for 1.0' in closed_end.reason


def test_with_a_bounded_dither_the_corrections_keep_the_tip_within_the_bound():
    bound = 0.002
    bench = PlantLoop(Settings(closed_loop=True, dither_max_sweep=bound))
    moves, move = [], bench._move

    def recorded(target):
        moves.append(target)
        return move(target)

    bench._move = recorded
    corrected = 0
    for x, z in reachable_goals(6):
        moves.clear()
        end = bench.run(x, z)
        assert end.state is GoalState.SUCCEEDED, end.reason
        corrected += end.values['iterations']
        # After the approach: the dither's lines, then per correction a line to its approach
        # point and one on to the corrected pose; each pose's approach point within the
        # bound's planned share of the pose's model tip (the old approach, 1 mm below in both
        # joints, went up to 4.2 mm on these goals).
        assert all(isinstance(m, TipPath) for m in moves[1:]), moves
        ends = [tuple(m.joints[-1]) for m in moves[1:]]
        corrections = ends[11:]                      # ten excursions and the return first
        assert len(corrections) == 2 * end.values['iterations']
        for below, pose in zip(corrections[0::2], corrections[1::2]):
            assert below[0] < pose[0]                  # q1 arrives moving up, every time
            sweep = np.hypot(*(np.asarray(MODEL.tip(*below)) - MODEL.tip(*pose)))
            assert sweep <= 0.8 * bound * 1.001, (below, pose, sweep)
    assert corrected >= 6                            # the loop had corrections to make


def test_an_outlier_does_not_move_the_robot():
    bench = PlantLoop()
    x, z = reachable_goals(1)[0]
    bench.outlier_at = 1.3 + 0.5 * FRAME             # during the first measurement
    end = bench.run(x, z)
    assert end.state is GoalState.SUCCEEDED and bench.executor._averager.outliers >= 1
    assert bench.true_error(x, z) <= 0.5e-3


def test_a_correction_beyond_the_joint_limits_stops_at_the_nearest_point():
    # The workspace corner of the model; the plant's thicker strips bend less, so the tip
    # needs more than q1 = 4 mm.
    bench = PlantLoop(plant=PlantParameters(strip_offset=0.0050))
    x, z = MODEL.tip(0.004, 0.050)
    end = bench.run(x, z)
    assert end.state is GoalState.ABORTED
    assert 'the correction leaves the joint limits' in end.reason
    assert 'stopped at the best pose' in end.reason
    assert bench.robot.q1 == pytest.approx(0.004)


def test_a_goal_preempts_the_correction():
    bench = PlantLoop()
    x, z = reachable_goals(1)[0]
    goal = TipGoal('1.000000000', x, 0.0, z)
    set_point = bench._take(bench.executor.submit(goal, bench.now))
    while set_point is not None:                      # through the move and the dither
        reached = bench._move(set_point)
        set_point = bench._take(bench.executor.on_joint_state(*reached, 0.0, 0.0, bench.now))
    bench.now += FRAME
    bench._take(bench.executor.on_tip_measured(*bench.robot.tip(), bench.now, bench.now))
    bench._take(bench.executor.submit(TipGoal('2.000000000', x, 0.0, z), bench.now))
    first = [s for s in bench.statuses if s.goal_id == '1.000000000' and s.state.terminal]
    assert [s.state for s in first] == [GoalState.PREEMPTED]


def test_closed_loop_through_the_testbed(rig):
    # Computed before: the stack does not run meanwhile (the joint states would go stale).
    goals, after_tracker = reachable_goals(3, seed=21), reachable_goals(1, seed=22)[0]
    # joint_states_timeout: the one-process testbed can starve its own executor for most of a
    # second on a busy machine; joint-state loss is tested elsewhere.
    # closed_loop_iterations: what is judged is where the loop ends, not how many corrections
    # it takes; with the plant's friction and the tracker's noise one goal once needed a
    # ninth (8 left it at 0.202 mm, tolerance 0.2 mm).
    bench = rig('system', parameters={'closed_loop': True, 'tracker_seed': 9,
                                      'closed_loop_iterations': 12,
                                      'joint_states_timeout': 3.0}).ready(30.0)
    plant = bench.testbed.tracker.link
    for x, z in goals:
        end = wait_terminal(bench, bench.client.send_goal(x, z), 30.0)
        assert end.message == 'succeeded', values(end)['reason']
        found = values(end)
        assert float(found['measured_error']) <= 0.0002 and int(found['iterations']) >= 1
        tip = plant.tip()
        assert np.hypot(tip[0] - x, tip[2] - z) <= 0.5e-3
        assert abs(float(found['out_of_plane']) - tip[1]) < 0.3e-3
    # The tracker stops: the next goal aborts, naming the topic.
    bench.testbed.tracker.timer.cancel()
    x, z = after_tracker
    end = wait_terminal(bench, bench.client.send_goal(x, z), 30.0)
    assert end.message == 'aborted' and 'no fresh tip_measured' in values(end)['reason']
