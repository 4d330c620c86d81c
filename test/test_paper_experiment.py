"""The main job: the paper's 35-configuration grid from the model."""

from crossstrip_ros.demo.paper_experiment import experiment_grid, main
from crossstrip_ros.kinematics import CrossStripModel
import pytest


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


def test_through_the_whole_stack(capsys, tmp_path):
    figure = tmp_path / 'fig7.png'
    assert main(['--q2', '35', '--q1', '-2', '2', '--figure', str(figure)]) == 0
    out = capsys.readouterr().out
    assert '[ 2/2] q2 = 35.0 mm, q1 = +2.0 mm: succeeded' in out
    rows = [line.split() for line in out.splitlines() if line.endswith('succeeded')
            and not line.startswith('[')]
    assert len(rows) == 2
    # goal x, reached x (mm) agree to the um; q1 as commanded; five dither cycles observed.
    for row in rows:
        assert abs(float(row[0]) - float(row[2])) < 1e-3 and row[7] == '5'
    assert [row[5] for row in rows] == ['-2.000', '2.000']
    assert figure.stat().st_size > 10000 and f'figure: {figure}' in out
