"""The main job: the paper's experiment, from the model and on the testbed's robot."""

from crossstrip_ros.demo.paper_experiment import experiment_grid, main
from crossstrip_ros.kinematics import CrossStripModel
from crossstrip_ros.measured.data import load_csv
from crossstrip_ros.measured.report import evaluate, summarize
import numpy as np
import pytest

MODEL = CrossStripModel()


def test_grid_has_the_35_paper_configurations():
    rows = experiment_grid(CrossStripModel())
    assert rows.shape == (35, 6)
    assert sorted({round(q2 * 1e3) for q2 in rows[:, 0]}) == [20, 25, 30, 35, 40, 45, 50]
    assert sorted({round(q1 * 1e3) for q1 in rows[:, 1]}) == [-4, -2, 0, 2, 4]


def test_printed_table(capsys):
    assert main(['--model-only']) == 0
    lines = capsys.readouterr().out.splitlines()
    assert len(lines) == 2 + 35
    assert lines[1].split() == ['q2', '[mm]', 'q1', '[mm]', 'kappa', '[1/m]', 'tip', 'x',
                                '[mm]', 'tip', 'z', '[mm]', 'heading', '[deg]']
    straight = [line.split() for line in lines[2:] if line.split()[1] == '0.0']
    assert len(straight) == 7
    assert all(row[2:] == ['0.000', '0.000', '78.000', '0.00'] for row in straight)
    # q2 = 50 mm, q1 = 4 mm: the extreme of Fig. 4, x = 49.747 mm, z = 53.919 mm,
    # heading = kappa (2 q2 - L) = 25.641 * 0.022 rad = 32.32 deg.
    extreme = [line.split() for line in lines if line.split()[:2] == ['50.0', '4.0']]
    assert extreme == [['50.0', '4.0', '25.641', '49.747', '53.919', '32.32']]


def test_bad_model_arguments_give_one_line_and_exit_2(capsys):
    assert main(['--model-only', '--length', '-1']) == 2
    err = capsys.readouterr().err
    assert err.count('\n') == 1 and 'length must be a positive finite number' in err


def test_help_exits_0(capsys):
    with pytest.raises(SystemExit) as stop:
        main(['--help'])
    assert stop.value.code == 0
    assert 'paper_experiment' in capsys.readouterr().out


@pytest.mark.stack
def test_through_the_whole_stack_on_the_ideal_plant(capsys, tmp_path):
    out, figures = tmp_path / 'poses.csv', tmp_path / 'figures'
    assert main(['--plant', 'ideal', '--q2', '25', '--q1', '-4', '2', '--seed', '3', '--out',
                 str(out), '--figures', str(figures)]) == 0
    printed = capsys.readouterr().out
    assert '[ 2/2] q2 = 25.0 mm, q1 = +2.0 mm: tip' in printed
    data = load_csv(out)
    # The configurations themselves were commanded (not an IK solution of their tips), and
    # on the ideal plant the tracked tip is the model's at them: tracker noise 0.25 mm RMS
    # averaged over 30 frames (0.05 mm), encoder counts 1 um.
    assert [(round(q1 * 1e3, 6), round(q2 * 1e3, 6)) for q1, q2, _ in data.poses()] == \
        [(-4.0, 25.0), (2.0, 25.0)]
    for error in evaluate(MODEL, data):
        assert error.tip_error < 0.15e-3 and error.out_of_plane < 1e-3
    # 9 points per pose as in the paper: the base, seven marks, the tip.
    assert len(data) == 18 and sorted(set(np.round(data.s * 1e3, 6))) == \
        [0, 10, 20, 30, 40, 50, 60, 70, 78]
    assert all((figures / f'report_{name}.png').stat().st_size > 10000
               for name in ('fig7_shapes', 'fig8_tip_error', 'fig9_out_of_plane'))


@pytest.mark.study
def test_the_physical_robot_reproduces_the_papers_errors(capsys, tmp_path):
    """Remirez & Webster (2015): mean tip error 3.6 mm, worst 7.2 mm, both largest at q2 = 20."""
    out = tmp_path / 'poses.csv'
    assert main(['--seed', '2015', '--samples', '20', '--out', str(out), '--figures', '']) == 0
    assert '[35/35] q2 = 50.0 mm, q1 = +4.0 mm' in capsys.readouterr().out
    errors = evaluate(MODEL, load_csv(out))
    summary = summarize(errors, MODEL.length)
    assert 3.1e-3 <= summary['mean_tip_error'] <= 4.1e-3
    assert 5.7e-3 <= summary['worst_tip_error'] <= 8.7e-3
    per_q2 = summary['per_q2']
    assert max(per_q2, key=lambda row: row[1])[0] == pytest.approx(0.020)
    assert max(per_q2, key=lambda row: row[3])[0] == pytest.approx(0.020)
    worst = max(errors, key=lambda e: e.tip_error)
    assert worst.q2 == pytest.approx(0.020)
