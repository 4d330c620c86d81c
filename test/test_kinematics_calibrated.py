"""The model with calibration parameters: length change and joint offsets."""

from crossstrip_ros.kinematics import CrossStripModel, REACHED_TOLERANCE
from crossstrip_testing.numeric import numeric_jacobian
from hypothesis import given, settings
from hypothesis import strategies as st
import numpy as np
import pytest

CALIBRATED = CrossStripModel(0.078, 0.0042, length_change=0.4, q1_offset=0.0003,
                             q2_offset=-0.001)
NOMINAL = CrossStripModel(0.078, 0.0042)


def test_defaults_are_the_paper_model():
    model = CrossStripModel()
    assert (model.length_change, model.q1_offset, model.q2_offset) == (0.0, 0.0, 0.0)
    assert repr(model) == 'CrossStripModel(length=0.078, sheath_inner_diameter=0.004)'


def test_length_change_is_a_longer_robot_with_the_same_strip_rule():
    # q1' = q1 - 0.0003; L' = L + 0.4 q1'; kappa = 2 q1' / (d L'); q2' = q2 + 0.001.
    q1, q2 = 0.0033, 0.03
    q1_eff = q1 - 0.0003
    longer = CrossStripModel(0.078 + 0.4 * q1_eff, 0.0042)
    np.testing.assert_allclose(CALIBRATED.tip(q1, q2), longer.tip(q1_eff, q2 + 0.001),
                               rtol=1e-14)
    assert CALIBRATED.centreline_length(q1) == pytest.approx(0.078 + 0.4 * q1_eff)
    expected = 2 * q1_eff / (0.0042 * (0.078 + 0.4 * q1_eff))
    assert CALIBRATED.curvature(q1) == pytest.approx(expected)
    assert CALIBRATED.insertion(CALIBRATED.curvature(q1)) == pytest.approx(q1, rel=1e-14)
    backbone = CALIBRATED.backbone(q1, q2, 7)
    np.testing.assert_allclose(backbone[-1, :2], CALIBRATED.tip(q1, q2), atol=1e-15)


@settings(max_examples=200, deadline=None)
@given(st.floats(-0.004, 0.004), st.floats(0.005, 0.07))
def test_calibrated_jacobian_matches_finite_differences(q1, q2):
    np.testing.assert_allclose(CALIBRATED.tip_jacobian(q1, q2),
                               numeric_jacobian(CALIBRATED, q1, q2), rtol=1e-5, atol=1e-7)


@settings(max_examples=300, deadline=None)
@given(st.floats(-0.004, 0.004), st.floats(0.020, 0.050))
def test_calibrated_round_trip(q1, q2):
    goal = CALIBRATED.tip(q1, q2)
    result = CALIBRATED.inverse(*goal)
    assert result.reachable, result.reason
    assert result.tip_error <= REACHED_TOLERANCE
    for a, b in result.solutions:
        assert np.hypot(*(CALIBRATED.tip(a, b) - goal)) <= REACHED_TOLERANCE
    if abs(q1 - 0.0003) >= 1e-4:
        assert any(abs(a - q1) < 1e-7 and abs(b - q2) < 1e-7 for a, b in result.solutions)


def test_calibrated_straight_and_unreachable():
    straight = CALIBRATED.inverse(0.0, 0.078, current=(0.0, 0.03))
    assert (straight.q1, straight.q2) == (0.0003, 0.03)
    # The calibrated robot grows with q1, so it reaches above L: compare with a dense search.
    far = CALIBRATED.inverse(0.0, 0.09)
    q1, q2 = np.linspace(-0.004, 0.004, 801), np.linspace(0.02, 0.05, 301)
    samples = CALIBRATED.tip(q1[:, None], q2[None, :]).reshape(-1, 2)
    brute = np.hypot(samples[:, 0], samples[:, 1] - 0.09).min()
    assert not far.reachable and brute - 3e-6 <= far.tip_error <= brute + 1e-12


@settings(max_examples=300, deadline=None)
@given(st.floats(-2.0, 2.0), st.floats(-0.002, 0.002), st.floats(-0.005, 0.005),
       st.floats(-0.004, 0.004), st.floats(0.020, 0.050))
def test_any_fitted_parameters_give_shapes_and_discs_at_every_joint_within_the_limits(
        length_change, q1_offset, q2_offset, q1, q2):
    # What calibrate and model_report may write, at any joint position the driver allows: the
    # backbone and both discs exist, the tip disc at the tip, the crossover disc on the backbone.
    from crossstrip_ros.kinematics.shapes import disc_poses
    model = CrossStripModel(length_change=length_change, q1_offset=q1_offset,
                            q2_offset=q2_offset)
    backbone = model.backbone(q1, q2, 21)
    crossover, tip_disc = disc_poses(model, q1, q2)
    np.testing.assert_allclose(tip_disc, backbone[-1], atol=1e-12)
    np.testing.assert_allclose(tip_disc[:2], model.tip(q1, q2), atol=1e-12)
    s = np.linspace(0.0, float(model.centreline_length(q1)), 21)
    assert s[0] <= q2 - q2_offset <= s[-1]
    np.testing.assert_allclose(crossover, model.backbone_at(q1, q2, [q2 - q2_offset])[0])
