"""hypothesis-driven fuzzing of every input handler's core: nothing raises but a clear error."""

import math
import re

from crossstrip_ros.driver.commands import limit_violation, parse_joint_command, \
    parse_trajectory
from crossstrip_ros.kinematics import CrossStripModel
from crossstrip_ros.trajectory import GoalExecutor, TERMINAL, TipGoal
from crossstrip_ros.trajectory.executor import STOP
from hypothesis import given, settings
from hypothesis import strategies as st

JOINTS = ['q1', 'q2']
LIMITS = {'q1': (-0.004, 0.004), 'q2': (0.020, 0.050)}
floats = st.floats(allow_nan=True, allow_infinity=True, width=64)
wild = st.one_of(floats, st.just(1e308), st.just(-1e308), st.just(5e-324), st.integers(-10, 10),
                 st.booleans(), st.text(max_size=3), st.none())
names = st.lists(st.sampled_from(['q1', 'q2', 'q3', '', 'Q1']), max_size=4)


# Every way a command can be refused, and nothing else (the reason names the cause).
COMMAND_ERRORS = re.compile(r'no joint names|\d+ names but \d+ positions|joint names repeat: '
                            r"\[.*\]|unknown joint\(s\) \[.*\] \(joints: \['q1', 'q2'\]\)|"
                            r'non-finite position for \[.*\]')
TRAJECTORY_ERRORS = re.compile(r'no points|point \d+: (' + COMMAND_ERRORS.pattern + r'|'
                               r'time_from_start .* s is not a finite non-negative time|'
                               r'time_from_start .* s does not increase \(previous .* s\))')


@settings(max_examples=500, deadline=None)
@given(names, st.lists(wild, max_size=4))
def test_joint_commands_parse_or_say_why(joint_names, positions):
    try:
        command = parse_joint_command(joint_names, positions, JOINTS)
    except ValueError as error:
        assert COMMAND_ERRORS.fullmatch(str(error)), str(error)
        return
    # Accepted: known names once each, one finite float each.
    assert set(command) <= set(JOINTS) and len(command) == len(joint_names)
    assert all(isinstance(v, float) and math.isfinite(v) for v in command.values())


@settings(max_examples=300, deadline=None)
@given(names, st.lists(st.tuples(st.lists(wild, max_size=3), wild), max_size=4))
def test_trajectories_parse_or_say_why(joint_names, points):
    try:
        plan = parse_trajectory(joint_names, points, JOINTS)
    except ValueError as error:
        assert TRAJECTORY_ERRORS.fullmatch(str(error)), str(error)
        return
    times = [t for t, _ in plan]
    assert times == sorted(times) and len(set(times)) == len(times) and times[0] >= 0.0


def in_limits(command):
    return all(LIMITS[j][0] <= v <= LIMITS[j][1] for j, v in command.items())


@settings(max_examples=300, deadline=None)
@given(st.dictionaries(st.sampled_from(['q1', 'q2', 'q9']), wild, max_size=3))
def test_the_limit_check_lets_only_in_limit_targets_through(command):
    reason = limit_violation(command, LIMITS)
    if reason:
        assert re.fullmatch(r"unknown joint 'q9' \(joints: q1, q2\)|"
                            r'q[12]: position .* is not a finite number|'
                            r'q[12]: position .* m is outside its limits \[.*, .*\] m',
                            reason), reason
    else:
        assert all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in
                   command.values())
        assert in_limits(command)


goal_values = st.one_of(st.floats(-0.1, 0.1), floats, st.just(1e300), st.just(-1e300))


@settings(max_examples=300, deadline=None)
@given(st.lists(st.tuples(goal_values, goal_values, goal_values,
                          st.sampled_from(['', 'crossstrip_base', 'world']),
                          st.sampled_from(['goal', 'cancel', 'joints', 'fault', 'clear'])),
                min_size=1, max_size=12))
def test_every_goal_ends_exactly_once_whatever_arrives(events):
    executor = GoalExecutor(CrossStripModel())
    executor.on_driver_state(True, '', 0.0)
    ends, now, q = {}, 0.0, (0.0, 0.035)
    executor.on_joint_state(q[0], q[1], 0.0, 0.0, now)
    submitted = []
    for number, (x, y, z, frame, kind) in enumerate(events):
        now += 0.01
        if kind == 'goal':
            goal_id = f'{number}.000000000'
            submitted.append(goal_id)
            statuses, command = executor.submit(TipGoal(goal_id, x, y, z, frame), now)
        elif kind == 'cancel':
            statuses, command = executor.cancel(now)
        elif kind == 'fault':
            statuses, command = executor.on_driver_state(False, 'fault: injected', now)
        elif kind == 'clear':
            statuses, command = executor.on_driver_state(True, '', now)
        else:
            statuses, command = executor.on_joint_state(q[0], q[1], 0.0, 0.0, now)
        for status in statuses:
            if status.state in TERMINAL:
                assert status.goal_id not in ends, 'a goal ended twice'
                ends[status.goal_id] = status.state
        if command is not None and command is not STOP:
            assert LIMITS['q1'][0] <= command[0] <= LIMITS['q1'][1]
            assert LIMITS['q2'][0] <= command[1] <= LIMITS['q2'][1]
            q = command
    # Drive the last goal home (or time it out): then every goal has ended.
    for _ in range(200):
        now += 0.01
        statuses, command = executor.on_joint_state(q[0], q[1], 0.0, 0.0, now)
        statuses += executor.tick(now)[0]
        for status in statuses:
            if status.state in TERMINAL:
                assert status.goal_id not in ends
                ends[status.goal_id] = status.state
        if command is not None and command is not STOP:
            q = command
        if executor.active is None and executor.stopping is None:
            break
    assert set(ends) == set(submitted)
