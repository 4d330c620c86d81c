"""``send_goal``: one tip goal from the command line, its states printed, its exit status."""

import re

from crossstrip_ros.clients import send_goal, spinning
from crossstrip_ros.kinematics import CrossStripModel
from crossstrip_testing.isolation import claim_domain
import pytest

MODEL = CrossStripModel()


@pytest.mark.parametrize('way', [[], ['--topic']], ids=['action', 'topic'])
def test_a_goal_that_succeeds_prints_its_states_and_exits_0(rig, capsys, way):
    bench = rig('system', parameters={'tracker_seed': 2}).ready(30.0)
    x, z = (float(v) for v in MODEL.tip(0.002, 0.030))
    with spinning(bench.executor):
        assert send_goal.main([str(x), str(z), '--timeout', '30'] + way) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[0].startswith('sent goal ') and lines[1].startswith('accepted: goal ')
    goal_id = lines[0].split()[2].rstrip(':')
    assert lines[1].startswith(f'accepted: goal {goal_id}')
    executing = [line for line in lines if line.startswith('executing (')]
    assert executing == ['executing (approaching, dither cycle 0)'] + [
        f'executing (dithering, dither cycle {cycle})' for cycle in range(1, 6)] + [
        'executing (measuring, dither cycle 5)']
    assert lines[-1].startswith(f'succeeded (goal_x {x:.6g}, goal_z {z:.6g}, q1 ')
    # Joints to the micrometre, not to float noise (0.029457000000000004).
    assert re.search(r', q1 -?[0-9]\.[0-9]{6}, q2 [0-9]\.[0-9]{6}, ', lines[-1]), lines[-1]
    measured = float(re.search(r'measured_error ([0-9.e-]+)', lines[-1]).group(1))
    assert 0.0 < measured < 0.01    # measured by the tracker (the nominal model: mm off)
    # Whichever way it came, goal_status reported the goal under the id printed.
    assert bench.client.terminal(goal_id).message == 'succeeded'


def test_ctrl_c_cancels_the_goal_and_the_slides_stop(rig, capsys, monkeypatch):
    from crossstrip_ros.clients import move_tip_client

    bench = rig('system').ready(30.0)
    follow = move_tip_client.MoveTipClient.follow
    calls = []

    def interrupted(self, handle, timeout, on_feedback):
        calls.append(timeout)
        if len(calls) == 1:                 # Ctrl-C while the goal runs
            follow(self, handle, 0.3, on_feedback)
            raise KeyboardInterrupt
        return follow(self, handle, timeout, on_feedback)

    monkeypatch.setattr(move_tip_client.MoveTipClient, 'follow', interrupted)
    x, z = (float(v) for v in MODEL.tip(-0.003, 0.045))
    with spinning(bench.executor):
        assert send_goal.main([str(x), str(z), '--timeout', '30']) == 1
    out, err = capsys.readouterr()
    assert 'canceling goal' in err
    assert out.splitlines()[-1].startswith('canceled: canceled by request; stopped at q1 ')


@pytest.mark.parametrize('way', [[], ['--topic']], ids=['action', 'topic'])
def test_a_rejected_goal_exits_1_with_the_reason(rig, capsys, way):
    bench = rig('system').ready(30.0)
    with spinning(bench.executor):
        assert send_goal.main(['0.2', '0.0', '--timeout', '30'] + way) == 1
    last = capsys.readouterr().out.splitlines()[-1]
    assert last.startswith('rejected: unreachable: goal (x=0.2, z=0) m is outside')


@pytest.mark.stack
@pytest.mark.parametrize('way, says', [
    ([], 'no move_tip action server within 0.5 s'),
    (['--topic'], 'no subscriber on /tip_goal within 0.5 s')], ids=['action', 'topic'])
def test_no_trajectory_node_exits_1_after_the_timeout(capsys, monkeypatch, way, says):
    # A domain of its own: a trajectory node of an earlier test may linger in discovery.
    monkeypatch.setenv('ROS_DOMAIN_ID', str(claim_domain()))
    assert send_goal.main(['0.0', '0.078', '--timeout', '0.5'] + way) == 1
    assert says in capsys.readouterr().err


def test_bad_arguments_exit_2(capsys):
    with pytest.raises(SystemExit) as stop:
        send_goal.main(['zero', '0.078'])
    assert stop.value.code == 2
