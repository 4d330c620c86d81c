"""Straight tip moves and the bounded dither through the stack: nodes, CAN, simulated drives."""

import re

from crossstrip_ros.kinematics import CrossStripModel
from crossstrip_ros.trajectory.tip_path import deviation
from crossstrip_testing import values, wait_terminal
import numpy as np
import pytest

MODEL = CrossStripModel()
# Both inside the workspace, joined by a segment that stays in it on one branch.
FIRST, SECOND = (0.003, 0.040), (0.001, 0.030)


def tip(q):
    return tuple(float(v) for v in MODEL.tip(*q))


def joints_since(bench, mark):
    states = bench.client.joint_states_since(mark)
    return np.array([state.position[:2] for state in states])


@pytest.fixture
def ideal(rig):
    def make(**parameters):
        return rig('system', parameters=dict({'plant': 'ideal', 'dither_enabled': False,
                                              'tip_path': 'straight'}, **parameters)).ready(30.0)
    return make


def test_the_tip_moves_along_the_segment_to_the_goal(ideal):
    bench = ideal()
    first = wait_terminal(bench, bench.client.send_goal(*tip(FIRST)), 30.0)
    assert first.message == 'succeeded' and values(first)['path'] == 'straight'
    mark = bench.client.joint_state_count
    end = wait_terminal(bench, bench.client.send_goal(*tip(SECOND)), 30.0)
    assert end.message == 'succeeded', values(end)['reason']
    assert values(end)['path'] == 'straight'
    joints = joints_since(bench, mark)
    assert len(joints) > 20
    # Measured by the driver's joint states on the simulated drives: the model tip stays
    # within 0.5 mm of the segment from the first goal's tip to the second's.
    start_tip = tip((float(values(first)['q1']), float(values(first)['q2'])))
    assert deviation(MODEL, joints, start_tip, tip(SECOND)) <= 0.5e-3
    # The values on the topic as a user reads them: joints to the micrometre, the goal (a
    # model tip, 17 digits as sent) and the errors to 0.1 um; no binary noise.
    for key, text in values(end).items():
        decimals = re.fullmatch(r'-?[0-9]+\.([0-9]+)', text)
        if decimals:
            assert len(decimals.group(1)) <= (6 if key[0] in 'qd' else 7), (key, text)
    assert len(values(end)['goal_x']) > 5           # the goal, not rounded to the millimetre


def test_a_straight_move_is_timed_by_the_drivers_profile_not_the_nodes_parameters(ideal):
    from rclpy.parameter import Parameter
    bench = ideal()
    assert wait_terminal(bench, bench.client.send_goal(*tip(FIRST)), 30.0).message == \
        'succeeded'
    # Ten times the driver's 0.02 m/s: a path timed by it would be refused by the driver.
    assert bench.testbed.trajectory.set_parameters(
        [Parameter('profile_velocity', value=[0.2, 0.2])])[0].successful
    mark = bench.client.joint_state_count
    end = wait_terminal(bench, bench.client.send_goal(*tip(SECOND)), 30.0)
    assert end.message == 'succeeded', values(end)['reason']
    assert values(end)['path'] == 'straight'
    states = bench.client.joint_states_since(mark)
    moving = [s for s in states if max(abs(v) for v in s.velocity[:2]) > 1e-4]
    assert moving                                 # q2 moves 10 mm within 0.02 m/s: 0.5 s+
    duration = (moving[-1].header.stamp.sec + moving[-1].header.stamp.nanosec * 1e-9) - (
        moving[0].header.stamp.sec + moving[0].header.stamp.nanosec * 1e-9)
    assert duration >= 0.45
    assert values(bench.client.driver_states[-1])['rejected_commands'] == '0'


def test_a_segment_out_of_reach_falls_back_to_a_joint_move_or_is_rejected(ideal):
    bench = ideal()
    start, goal = (-0.003, 0.022), (0.003, 0.048)        # the segment leaves the workspace
    assert wait_terminal(bench, bench.client.send_goal(*tip(start)), 30.0).message == \
        'succeeded'
    end = wait_terminal(bench, bench.client.send_goal(*tip(goal)), 30.0)
    assert end.message == 'succeeded' and values(end)['path'] == 'joint'
    assert values(end)['reason'].startswith('joint move: the straight line leaves the ')
    from rclpy.parameter import Parameter
    assert bench.testbed.trajectory.set_parameters(
        [Parameter('tip_path_fallback', value='reject')])[0].successful
    refused = wait_terminal(bench, bench.client.send_goal(*tip(start)), 30.0)   # and back
    assert refused.message == 'rejected'
    assert values(refused)['reason'].startswith('no straight path: the straight line leaves ')


def test_a_bounded_dither_keeps_the_tip_within_the_bound(ideal):
    # Two cycles: the bound is judged at every joint state of each; five took 15 s.
    bench = ideal(dither_enabled=True, dither_max_sweep=0.001, dither_cycles=2,
                  tip_path='joint')
    q = (0.002, 0.035)                  # |dtip/dq1| ~ 7.6: the paper's dither sweeps 7.6 mm
    goal_id = bench.client.send_goal(*tip(q))

    def dithering():
        return any(s.message == 'executing' and values(s).get('phase') == 'dithering'
                   for s in bench.client.history(goal_id))

    assert bench.until(dithering, 30.0)
    mark = bench.client.joint_state_count       # the approach is over: the dither begins
    end = wait_terminal(bench, goal_id, 30.0)
    assert end.message == 'succeeded'
    amplitude = float(values(end)['dither_amplitude'])
    q2_amplitude = float(values(end)['dither_q2_amplitude'])
    assert 0.0 < amplitude < 0.001 and q2_amplitude != 0.0
    # The joints the drives went through during the dither, from their joint states: the
    # model tip within the 1 mm bound of the goal's.
    joints = joints_since(bench, mark)
    # Joint states may trail the status by a frame or two: the dither starts at the goal.
    joints = joints[np.flatnonzero(np.abs(joints - q).max(axis=1) <= 1e-5)[0]:]
    assert len(joints) > 20
    tips = np.array(MODEL.tip(joints[:, 0], joints[:, 1]))
    assert np.hypot(*(tips - tip(q)).T).max() <= 1.0e-3
