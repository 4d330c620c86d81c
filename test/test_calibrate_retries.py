"""
calibrate's poses through goals: a goal that ended for a passing reason is tried again.

The procedure (``measure_goal_poses``) against scripted clients: what the trajectory node
answers each goal, and a driver that is ready again. No ROS graph.
"""


from crossstrip_ros.clients.grid import measure_goal_poses, RETRIES
from crossstrip_ros.kinematics import CrossStripModel
from diagnostic_msgs.msg import DiagnosticStatus, KeyValue
import numpy as np
import pytest

MODEL = CrossStripModel()
POSES = [(0.0, 0.03), (0.002, 0.04)]


def end(message, reason=''):
    values = [KeyValue(key='reason', value=reason)] if reason else []
    return DiagnosticStatus(message=message, values=values)


class Goals:
    """A trajectory node that answers each goal with the next of ``ends``."""

    def __init__(self, ends):
        self.ends, self.sent = list(ends), []

    def send(self, x, z):
        self.sent.append((x, z))
        return str(len(self.sent))

    def wait(self, goal_id, timeout):
        return self.ends.pop(0)


class Joints:
    """A driver whose joints are where the goal went, ready again at once, and a tracker."""

    def __init__(self):
        self.joints = (0.0, 0.03, 0.0, 0.0)
        self.readied = 0
        self.moves = []

    def move(self, q1, q2, timeout):
        self.moves.append((q1, q2))

    def wait_ready(self, timeout):
        self.readied += 1

    def measure(self, samples, timeout):
        return np.array([0.001, 0.0, 0.07]), np.zeros(3)


def run(ends, **kwargs):
    goals, joints, said = Goals(ends), Joints(), []
    poses = list(measure_goal_poses(
        joints, goals, POSES, MODEL, on_skip=lambda *a: said.append(('skip',) + a),
        on_retry=lambda *a: said.append(('retry',) + a), **kwargs))
    return poses, goals, joints, said


def test_a_goal_lost_to_a_pause_is_tried_again_once_the_driver_is_ready():
    lost = end('aborted', 'joint states lost: none for 1.512 s (timeout 0.5 s); paused ...')
    poses, goals, joints, said = run([lost, end('succeeded'), end('succeeded')])
    assert len(poses) == 2 and len(goals.sent) == 3
    assert goals.sent[0] == goals.sent[1]                  # the same goal again
    assert said == [('retry', 0.0, 0.03, 1, 'aborted: ' + values_reason(lost))]
    assert joints.readied == 1


def values_reason(status):
    return status.values[0].value


def test_a_pose_that_keeps_failing_is_skipped_with_why_and_the_run_goes_on():
    preempted = end('preempted', 'preempted by goal 9.000000000')
    poses, goals, _, said = run([preempted] * (1 + RETRIES) + [end('succeeded')])
    assert len(poses) == 1 and len(goals.sent) == 2 + RETRIES
    assert said[-1] == ('skip', 0.0, 0.03, f'{1 + RETRIES} tries, the last preempted: '
                                           'preempted by goal 9.000000000')
    assert [s[0] for s in said] == ['retry'] * RETRIES + ['skip']


def test_an_unreachable_pose_is_skipped_at_once_and_a_canceled_goal_stops_the_run():
    outside = end('rejected', 'unreachable: goal (x=0.1, z=0) m is outside the workspace ...')
    poses, goals, _, said = run([outside, end('succeeded')])
    assert len(poses) == 1 and len(goals.sent) == 2
    assert said == [('skip', 0.0, 0.03, values_reason(outside))]
    with pytest.raises(RuntimeError, match='the goal for q1 0.000 mm, q2 30.000 mm canceled: '
                                           'canceled by request'):
        run([end('canceled', 'canceled by request')])


def test_no_outcome_and_closed_loop_stop_the_run():
    with pytest.raises(RuntimeError, match='had no outcome within 30 s'):
        run([None])
    closed = end('succeeded')
    closed.values.append(KeyValue(key='iterations', value='2'))
    with pytest.raises(RuntimeError, match='runs in closed loop'):
        run([closed])


def test_no_retries_skips_at_the_first_failure():
    poses, goals, _, said = run([end('aborted', 'x'), end('succeeded')], retries=0)
    assert len(poses) == 1 and said == [('skip', 0.0, 0.03, '1 try, the last aborted: x')]


def test_every_pose_of_the_paper_grid_starts_where_its_goal_ends_on_the_grids_branch():
    # Seven of the 28 tips have a second configuration in the limits, and every q2 solves the
    # straight robot's: from where the previous pose left the slides, the node's IK and
    # straight path took them to [1/28] q1 +2.312, q2 25.357 mm for (-2, 20) mm, and the
    # q1 = 0 poses to q2 22.6-23.5 mm. Judged by the node's own planning.
    from crossstrip_ros.clients.grid import branch_start, dithered_from_below, parse_grid
    from crossstrip_ros.trajectory.tip_path import plan_straight
    limits = ((-0.004, 0.004), (0.020, 0.050))
    starts = {}
    for q1, q2 in dithered_from_below(parse_grid('paper')):
        start = branch_start(MODEL, q1, q2, *limits)
        x, z = (float(v) for v in MODEL.tip(q1, q2))
        solution = MODEL.inverse(x, z, *limits, current=start)
        assert (solution.q1, solution.q2) == pytest.approx((q1, q2), abs=1e-9)
        path = plan_straight(MODEL, start, (x, z), *limits, (0.02, 0.02), (0.2, 0.2))
        assert path.reason or tuple(path.joints[-1]) == pytest.approx((q1, q2), abs=1e-9)
        starts[(q1, q2)] = start
    assert starts[(-0.002, 0.020)] == (0.0, 0.020)      # from the straight robot, bent in
    assert starts[(0.0, 0.035)] == (0.0, 0.035)         # the straight robot's q2 is kept
    assert starts[(0.002, 0.050)] != (0.0, 0.050)       # q2's limit: that path takes the other


def test_each_goal_starts_from_its_branch_start_and_an_off_grid_end_is_said():
    goals, joints, said = Goals([end('succeeded'), end('succeeded')]), Joints(), []
    poses = list(measure_goal_poses(
        joints, goals, POSES, MODEL, limits=((-0.004, 0.004), (0.020, 0.050)),
        on_off_grid=lambda *a: said.append(a)))
    assert joints.moves == [(0.0, 0.03), (0.0, 0.04)]
    assert len(poses) == 2
    # The scripted joints stay at (0, 30) mm: the second pose, (2, 40) mm, ended off its grid.
    assert said == [(0.002, 0.04, (0.0, 0.03))]


def test_the_configurations_still_to_measure_are_those_no_pose_of_the_csv_lies_near():
    from crossstrip_ros.clients.grid import MEASURED_MATCH, still_to_measure
    grid = [(0.0, 0.02), (0.002, 0.02), (0.0, 0.025)]
    measured = [(0.0, 0.02 + 0.5 * MEASURED_MATCH), (0.002 + 2 * MEASURED_MATCH, 0.02)]
    assert still_to_measure(grid, measured) == [(0.002, 0.02), (0.0, 0.025)]
    assert still_to_measure(grid, []) == grid


def test_a_csv_appended_to_keeps_its_header_and_rows(tmp_path):
    from crossstrip_ros.measured.data import CsvWriter, load_csv
    path = tmp_path / 'run.csv'
    with CsvWriter(path, 'first run') as writer:
        writer.write([(0.0, 0.02, 0.078, 0.001, 0.0, 0.077)])
    with CsvWriter(path, 'second run', append=True) as writer:
        writer.write([(0.002, 0.03, 0.078, 0.002, 0.0, 0.076)])
    data = load_csv(path)
    assert list(data.q2) == [0.02, 0.03] and path.read_text().count('# ') == 1
