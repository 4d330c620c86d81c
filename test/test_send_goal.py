"""``send_goal``: one tip goal from the command line, its states printed, its exit status."""

from crossstrip_ros.clients import send_goal, spinning
from crossstrip_ros.kinematics import CrossStripModel
import pytest

MODEL = CrossStripModel()


def test_a_goal_that_succeeds_prints_its_states_and_exits_0(rig, capsys):
    bench = rig('system', parameters={'tracker_seed': 2}).ready(30.0)
    x, z = (float(v) for v in MODEL.tip(0.002, 0.030))
    with spinning(bench.executor):
        assert send_goal.main([str(x), str(z), '--timeout', '30']) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[0].startswith('sent goal ') and lines[1].startswith('accepted: goal ')
    executing = [line for line in lines if line.startswith('executing (')]
    assert executing == ['executing (approaching, dither cycle 0)'] + [
        f'executing (dithering, dither cycle {cycle})' for cycle in range(1, 6)] + [
        'executing (measuring, dither cycle 5)']
    assert lines[-1].startswith('succeeded (goal_x ') and 'measured_error' in lines[-1]


def test_a_rejected_goal_exits_1_with_the_reason(rig, capsys):
    bench = rig('system').ready(30.0)
    with spinning(bench.executor):
        assert send_goal.main(['0.2', '0.0', '--timeout', '30']) == 1
    last = capsys.readouterr().out.splitlines()[-1]
    assert last.startswith('rejected: unreachable: goal (x=0.2, z=0) m is outside')


def test_no_trajectory_node_exits_1_after_the_timeout(capsys):
    assert send_goal.main(['0.0', '0.078', '--timeout', '0.5']) == 1
    assert 'no subscriber on /tip_goal within 0.5 s' in capsys.readouterr().err


def test_bad_arguments_exit_2(capsys):
    with pytest.raises(SystemExit) as stop:
        send_goal.main(['zero', '0.078'])
    assert stop.value.code == 2
