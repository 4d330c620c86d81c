"""Calibration that holds on plants it was not written for: held-out choice, open-loop error."""

from crossstrip_ros.kinematics import CrossStripModel
from crossstrip_ros.measured.calibration import calibrate, format_selection, held_out_error, \
    PAPER_FIT, select
from crossstrip_ros.measured.data import from_rows
from crossstrip_testing.calibration_lab import calibration_configurations, evaluation_goals, \
    NOMINAL, open_loop_error, PLANTS, take_poses
import numpy as np
import pytest

pytestmark = pytest.mark.study      # the tier (doc/tests-and-benchmarks.md)

TRUTH = CrossStripModel(0.078, 0.0045, length_change=0.3, q1_offset=0.0002, q2_offset=-0.001,
                        base_rotation=0.03, friction_bias=1.2e-4)


def tips_of(model, poses, noise=0.0, seed=0):
    """Measurements of ``model``'s tips at the poses, with Gaussian noise (m) per axis."""
    rng = np.random.default_rng(seed)
    rows = []
    for q1, q2 in poses:
        x, z = model.tip(q1, q2) + rng.normal(0.0, noise, 2)
        rows.append((q1, q2, 0.078, x, 0.0, z))
    return from_rows(rows)


def test_the_held_out_choice_finds_the_structure_the_data_came_from():
    poses = calibration_configurations(random=25)
    data = tips_of(TRUTH, poses, noise=5e-5)
    selection = select(data)
    assert 'friction_bias' in selection.fit, format_selection(selection)
    fitted, errors = selection.calibration.values, selection.calibration.uncertainties
    truth = {'sheath_inner_diameter': 0.0045, 'length_change': 0.3, 'q1_offset': 0.0002,
             'q2_offset': -0.001, 'base_rotation': 0.03, 'friction_bias': 1.2e-4}
    for name, value in truth.items():                # each within 3 standard errors
        assert abs(fitted[name] - value) <= 3 * errors[name], (name, fitted[name], errors[name])
    # The bias turns the tip by 4 b / d, much as a base rotation does: said.
    assert any('friction_bias and base_rotation are correlated' in warning
               for warning in selection.calibration.warnings), selection.calibration.warnings
    # The paper's five cannot express the bias: held out, they predict far worse.
    errors = dict(selection.held_out)
    assert errors[PAPER_FIT] > 2 * errors[selection.fit], selection.held_out
    # And data of the paper's own arcs keep the paper's five: the richer sets do not pay.
    arcs = tips_of(CrossStripModel(0.078, 0.0045, base_rotation=0.03), poses, noise=5e-5)
    assert select(arcs).fit == PAPER_FIT


def test_held_out_errors_need_poses_and_a_fit_warns_of_what_data_cannot_pin_down():
    few = tips_of(TRUTH, calibration_configurations(random=0)[:8])
    with pytest.raises(ValueError, match='8 poses are too few for 5-fold held-out errors'):
        held_out_error(few, PAPER_FIT)
    # One value of q2 only: the q2 offset and the length change cannot be told apart from d.
    one_column = tips_of(TRUTH, [(q1, 0.035) for q1 in np.linspace(-0.004, 0.004, 12)], 1e-5)
    warnings = calibrate(one_column, fit=PAPER_FIT).warnings
    assert any('not pinned down' in w or 'correlated' in w for w in warnings), warnings


@pytest.mark.parametrize('name', sorted(PLANTS))
def test_calibrated_open_loop_holds_within_1_mm_on_each_plant(name):
    plant = PLANTS[name]
    data = take_poses(plant)
    assert len(data.poses()) >= 60
    selection = select(data)
    calibrated = selection.calibration.model()
    goals = evaluation_goals(plant, (NOMINAL, calibrated), count=30)
    nominal, after = (open_loop_error(plant, model, goals) for model in (NOMINAL, calibrated))
    print(f'{name}: nominal {nominal * 1e3:.2f} mm, calibrated {after * 1e3:.2f} mm\n'
          f'{format_selection(selection)}')
    assert after <= 1.0e-3 and after <= 0.4 * nominal, (nominal, after)
    # The held-out error says what the open loop will do, to within the friction's memory.
    chosen = dict(selection.held_out)[selection.fit]
    assert chosen == pytest.approx(after, abs=0.4e-3)
