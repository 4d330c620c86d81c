"""Measured data: CSV validation, the report on hand-made data, calibration on synthetic data."""

import math
from pathlib import Path

from crossstrip_ros.kinematics import CrossStripModel
from crossstrip_ros.measured.calibration import calibrate, PAPER_FIT, write_yaml
from crossstrip_ros.measured.cli import report_main, workspace_main
from crossstrip_ros.measured.data import from_rows, load_csv, MeasurementError, save_csv
from crossstrip_ros.measured.report import evaluate, summarize
from crossstrip_ros.measured.synthetic import synthesize
from crossstrip_ros.nodes.kinematics_node import KinematicsNode
import numpy as np
import pytest
import rclpy

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = ROOT / 'data' / 'example_measurements.csv'
MODEL = CrossStripModel()
TRUE = CrossStripModel(0.078, 0.0045, length_change=0.3, q1_offset=0.0002, q2_offset=-0.0015)
PAPER_Q1 = np.array([-4, -2, 0, 2, 4]) * 1e-3
PAPER_Q2 = np.arange(20, 51, 5) * 1e-3


@pytest.mark.parametrize('text, message', [
    ('q1,q2,s,x,y\n0,0.03,0,0,0\n', ':1: header must name the columns'),
    ('q1,q2,s,x,y,z\n0,0.03,0,0,0\n', ':2: expected 6 fields, got 5'),
    ('q1,q2,s,x,y,z\n0,0.03,0,0,0,0\n0,0.03,abc,0,0,0\n', ":3: column s: 'abc' is not a number"),
    ('# a comment\nq1,q2,s,x,y,z\n0,0.03,0.078,0,nan,0\n', ":3: column y: 'nan' is not finite"),
    ('q1,q2,s,x,y,z\n0,0.03,-0.01,0,0,0\n', ':2: column s: arc length -0.01 m is negative'),
    ('q1,q2,s,x,y,z\n', ': no measured points after the header'),
    ('', ': no header line'),
])
def test_malformed_files_name_file_line_and_column(tmp_path, text, message):
    path = tmp_path / 'bad.csv'
    path.write_text(text)
    with pytest.raises(MeasurementError) as error:
        load_csv(path)
    assert str(error.value).startswith(str(path)) and message in str(error.value)


def test_columns_in_any_order_and_a_round_trip(tmp_path):
    path = tmp_path / 'shuffled.csv'
    path.write_text('z,y,x,s,q2,q1\n0.078,0,0,0.078,0.03,0\n0,0,0,0,0.03,0\n')
    data = load_csv(path)
    assert data.z.tolist() == [0.078, 0.0] and data.q2.tolist() == [0.03, 0.03]
    [(q1, q2, rows)] = data.poses()
    assert (q1, q2) == (0.0, 0.03) and data.s[rows].tolist() == [0.0, 0.078]
    save_csv(tmp_path / 'again.csv', data)
    again = load_csv(tmp_path / 'again.csv')
    assert again.z.tolist() == data.z.tolist()


def test_report_numbers_by_hand(tmp_path):
    # Pose A (q1 = 0, q2 = 30 mm): the model tip is (0, 78) mm; measured (1, 2, 78) mm:
    # tip error sqrt(1 + 4) = 2.236 mm, out of plane 2 mm. Pose B (q1 = 2 mm, q2 = 39 mm):
    # measured 3 mm below the model tip: 3 mm, in plane.
    tip_b = MODEL.tip(0.002, 0.039).tolist()
    path = tmp_path / 'tiny.csv'
    path.write_text('q1,q2,s,x,y,z\n'
                    '0,0.03,0,0,0,0\n0,0.03,0.078,0.001,0.002,0.078\n'
                    '0.002,0.039,0,0,0,0\n'
                    f'0.002,0.039,0.078,{tip_b[0]!r},0,{tip_b[1] - 0.003!r}\n')
    errors = evaluate(MODEL, load_csv(path))
    assert [e.tip_error for e in errors] == pytest.approx([math.sqrt(5e-6), 0.003], abs=1e-12)
    summary = summarize(errors, 0.078)
    assert summary['mean_tip_error'] == pytest.approx((math.sqrt(5e-6) + 0.003) / 2)
    assert summary['worst_tip_error_percent'] == pytest.approx(100 * 0.003 / 0.078)
    (q2_a, mean_a, pct_a, out_a, out_pct_a), (q2_b, mean_b, _, out_b, _) = summary['per_q2']
    assert (q2_a, q2_b) == (0.03, 0.039)
    assert mean_a == pytest.approx(math.sqrt(5e-6)) and pct_a == pytest.approx(
        100 * math.sqrt(5e-6) / 0.078)
    assert (out_a, out_pct_a, out_b) == pytest.approx((0.002, 100 * 0.002 / 0.078, 0.0))


def test_paper_model_on_its_own_data_has_no_error():
    data = synthesize(MODEL, PAPER_Q1, PAPER_Q2)
    summary = summarize(evaluate(MODEL, data), MODEL.length)
    assert len(data) == 35 * 9 and summary['worst_tip_error'] < 1e-12


def test_calibration_recovers_the_parameters():
    turned = CrossStripModel(0.078, 0.0045, length_change=0.3, q1_offset=0.0002,
                             q2_offset=-0.0015, base_rotation=0.02)
    data = synthesize(turned, PAPER_Q1, PAPER_Q2, noise=1e-4, out_of_plane=1e-3, seed=7)
    result = calibrate(data)
    values, sigma = result.values, result.uncertainties
    # Stated tolerances (0.1 mm noise on 315 points): d 0.01 mm, q1 offset 0.01 mm, q2 offset
    # 0.05 mm, base rotation 1 mrad, length change 0.01.
    assert values['sheath_inner_diameter'] == pytest.approx(0.0045, abs=1e-5)
    assert values['q1_offset'] == pytest.approx(0.0002, abs=1e-5)
    assert values['q2_offset'] == pytest.approx(-0.0015, abs=5e-5)
    assert values['base_rotation'] == pytest.approx(0.02, abs=1e-3)
    assert values['length_change'] == pytest.approx(0.3, abs=1e-2)
    assert set(sigma) == set(PAPER_FIT)                 # the refinements stay fixed at 0
    assert (values['friction_bias'], values['contact_loss']) == (0.0, 0.0)
    for name in sigma:
        assert 0.0 < sigma[name] < {'sheath_inner_diameter': 1e-5, 'q1_offset': 1e-5,
                                    'q2_offset': 5e-5, 'base_rotation': 1e-3,
                                    'length_change': 1e-2}[name]
    assert result.rms_after < 0.15e-3 < result.rms_before
    assert result.tip_mean_after < result.tip_mean_before


def test_too_few_points_for_the_fit_are_refused_by_name():
    # Two poses of tips only (what calibrate measures): four coordinates for five parameters.
    rows = [(q1, q2, 0.078, MODEL.tip(q1, q2)[0], 0.0, MODEL.tip(q1, q2)[1])
            for q1, q2 in ((0.002, 0.03), (0.002, 0.04))]
    with pytest.raises(ValueError, match=r'2 poses \(2 measured points, 4 coordinates\) are '
                                         r'too few to fit 5 parameters \(sheath_inner_diameter'):
        calibrate(from_rows(rows))
    rows.append((-0.002, 0.03, 0.078, *MODEL.tip(-0.002, 0.03)[:1], 0.0,
                 MODEL.tip(-0.002, 0.03)[1]))
    assert calibrate(from_rows(rows)).rms_after < 1e-6      # three are enough to run


def test_a_run_too_short_for_the_fit_keeps_its_csv_writes_no_yaml_and_says_why(
        tmp_path, capsys):
    from crossstrip_ros.clients.grid import Pose
    from crossstrip_ros.measured.recording import measure_and_report

    poses = [Pose(q1, q2, (q1, q2), np.array([MODEL.tip(q1, q2)[0], 0.0, MODEL.tip(q1, q2)[1]]),
                  np.zeros(3), 1.0) for q1, q2 in ((0.002, 0.03), (0.002, 0.04))]
    out, yaml = tmp_path / 'cal.csv', tmp_path / 'cal.yaml'
    status = measure_and_report((pose for pose in poses), str(out), MODEL, '', 'calibrate',
                                None, 'test', yaml_path=str(yaml))
    said = capsys.readouterr()
    assert status == 1 and not yaml.exists() and len(load_csv(out).poses()) == 2
    assert 'calibrate: no calibration written: 2 poses (2 measured points, 4 coordinates) ' \
           'are too few to fit 5 parameters' in said.err, said.err


def test_the_calibration_yaml_loads_into_the_nodes_unchanged(tmp_path):
    result = calibrate(synthesize(TRUE, PAPER_Q1, PAPER_Q2, seed=3))
    path = write_yaml(tmp_path / 'calibration.yaml', result)
    context = rclpy.Context()
    rclpy.init(args=['node', '--ros-args', '--params-file', str(path)], context=context)
    try:
        node = KinematicsNode(context=context)
        model = node.model
        assert model.sheath_inner_diameter == result.values['sheath_inner_diameter']
        assert model.length_change == result.values['length_change']
        assert (model.q1_offset, model.q2_offset) == (result.values['q1_offset'],
                                                      result.values['q2_offset'])
        node.destroy_node()
    finally:
        rclpy.try_shutdown(context=context)


@pytest.mark.study
def test_model_report_command(tmp_path, capsys):
    status = report_main([str(EXAMPLE), '--calibrate', '--yaml', str(tmp_path / 'fit.yaml'),
                          '--figures', str(tmp_path / 'figures')])
    out = capsys.readouterr().out
    assert status == 0
    assert "Model error (the paper's model): 35 poses" in out and 'Calibration (' in out
    assert (tmp_path / 'fit.yaml').read_text().count('ros__parameters') == 1
    names = sorted(p.name for p in (tmp_path / 'figures').iterdir())
    assert 'report_fig7_shapes.png' in names and 'calibrated_fig9_out_of_plane.png' in names
    bad = tmp_path / 'bad.csv'
    bad.write_text('q1,q2,s,x,y,z\n0,0.03,x,0,0,0\n')
    assert report_main([str(bad), '--figures', '']) == 2
    err = capsys.readouterr().err
    assert err.count('\n') == 1 and f'{bad}:2: column s' in err


def test_plot_workspace_command(tmp_path, capsys):
    output = tmp_path / 'fig4.png'
    assert workspace_main(['--output', str(output)]) == 0
    out = capsys.readouterr().out
    assert 'tip x from -49.747 to 49.747 mm, z from 53.919 to 78.000 mm' in out
    assert output.stat().st_size > 10000
    assert workspace_main(['--q1-limits', '0.004', '-0.004']) == 2


def test_the_per_q2_rows_take_measured_joints_a_count_apart_as_one():
    from crossstrip_ros.measured.report import PoseError, summarize
    errors = [PoseError(q1, q2, (0.0, 0.0, 0.0), (0.0, 0.0), error, error, 0.0)
              for q1, q2, error in ((0.0, 0.025, 1e-3), (0.002, 0.024999, 3e-3),
                                    (0.004, 0.025001, 2e-3), (0.0, 0.030, 4e-3))]
    rows = summarize(errors, 0.078)['per_q2']
    assert [row[0] for row in rows] == [0.025, 0.03]
    assert rows[0][1] == pytest.approx(2e-3)
