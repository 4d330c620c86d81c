"""The refined sections (friction bias, curvature lost at the disc): FK, Jacobian and IK."""

import math

from crossstrip_ros.kinematics import CrossStripModel, REACHED_TOLERANCE
from crossstrip_ros.kinematics import sections
from hypothesis import example, given, settings
from hypothesis import strategies as st
import numpy as np
import pytest

REFINED = CrossStripModel(0.078, 0.0046, length_change=0.35, q1_offset=0.0002,
                          q2_offset=-0.0008, base_rotation=0.04, friction_bias=3.5e-5,
                          contact_loss=0.4, contact_length=0.004)
# Refined in name only: the integrated sections with nothing to refine (a loss of 1e-300).
INTEGRATED = CrossStripModel(0.078, 0.0042, length_change=0.4, q1_offset=0.0003,
                             contact_loss=1e-300)
CLOSED_FORM = CrossStripModel(0.078, 0.0042, length_change=0.4, q1_offset=0.0003)


def adaptive_tip(q, crossover, length, diameter, bias, loss, reach):
    """Return the tip P = z + i x by scipy's adaptive quadrature of exp(i phi): a reference."""
    from scipy.integrate import quad

    kappa_1, kappa_2 = sections.curvatures(q, crossover, length, diameter, bias)
    total = 0.0
    for a, b in ((0.0, crossover), (crossover, length)):
        for part, unit in ((np.cos, 1.0), (np.sin, 1j)):
            total += unit * quad(lambda s: part(sections.angle(
                s, crossover, kappa_1, kappa_2, loss, reach)), a, b, epsabs=1e-15,
                epsrel=1e-13, limit=200)[0]
    return total


def test_defaults_are_the_paper_model_in_closed_form():
    model = CrossStripModel()
    assert (model.friction_bias, model.contact_loss, model.refined) == (0.0, 0.0, False)
    assert model.arcs is model


def test_the_integrated_sections_with_nothing_to_refine_are_the_closed_form_arcs():
    assert INTEGRATED.refined
    q1, q2 = np.meshgrid(np.linspace(-0.004, 0.004, 9), np.linspace(0.02, 0.05, 7))
    np.testing.assert_allclose(INTEGRATED.tip(q1, q2), CLOSED_FORM.tip(q1, q2), atol=1e-15)
    np.testing.assert_allclose(INTEGRATED.tip_heading(q1, q2), CLOSED_FORM.tip_heading(q1, q2),
                               atol=1e-14)
    # The Jacobian by central differences against the closed form's analytic one.
    for a, b in ((0.003, 0.03), (-0.0021, 0.047), (0.0005, 0.021)):
        np.testing.assert_allclose(INTEGRATED.tip_jacobian(a, b), CLOSED_FORM.tip_jacobian(a, b),
                                   rtol=1e-7, atol=1e-8)
    s = np.linspace(0.0, float(CLOSED_FORM.centreline_length(0.003)), 11)
    np.testing.assert_allclose(INTEGRATED.backbone_at(0.003, 0.03, s),
                               CLOSED_FORM.backbone_at(0.003, 0.03, s), atol=1e-15)


@pytest.mark.parametrize('q, crossover, reach', [
    (0.004, 0.02, 0.001), (-0.003, 0.035, 0.004), (0.001, 0.05, 0.02), (0.0, 0.03, 0.004)])
def test_the_quadrature_matches_an_adaptive_one(q, crossover, reach):
    length = 0.078 + 0.35 * q
    arguments = (q, crossover, length, 0.0046, 3.5e-5, 0.4, reach)
    assert abs(sections.tip_complex(*arguments) - adaptive_tip(*arguments)) <= 1e-12


def test_the_friction_bias_turns_the_tip_by_4_b_over_d():
    # Section 1 bends by kappa l1 + 2b/d, section 2 back by kappa l2 - 2b/d: the tip's heading
    # is the arcs' kappa (2 l1 - L) plus 4 b / d, whatever the joints.
    bias = CrossStripModel(0.078, 0.004, friction_bias=2e-5)
    arcs = CrossStripModel(0.078, 0.004)
    for q1, q2 in ((0.003, 0.03), (-0.002, 0.045), (0.0, 0.025)):
        assert bias.tip_heading(q1, q2) == pytest.approx(
            arcs.tip_heading(q1, q2) + 4 * 2e-5 / 0.004, abs=1e-14)


def test_the_contact_loss_heading_by_hand():
    # phi(L) = kappa [l1 - c lam (1 - e^(-l1/lam))] - kappa [l2 - c lam (1 - e^(-l2/lam))].
    model = CrossStripModel(0.078, 0.004, contact_loss=0.3, contact_length=0.005)
    q1, q2 = 0.003, 0.03
    kappa, l1, l2 = 2 * q1 / (0.004 * 0.078), q2, 0.078 - q2
    expected = kappa * (l1 - 0.3 * 0.005 * (1 - math.exp(-l1 / 0.005))) \
        - kappa * (l2 - 0.3 * 0.005 * (1 - math.exp(-l2 / 0.005)))
    assert model.tip_heading(q1, q2) == pytest.approx(expected, abs=1e-14)
    s = np.linspace(0.0, 0.078, 40)
    points = model.backbone_at(q1, q2, s)
    np.testing.assert_allclose(points[-1, :2], model.tip(q1, q2), atol=1e-15)
    assert points[-1, 2] == pytest.approx(expected, abs=1e-14)


@settings(max_examples=150, deadline=None)
@given(st.floats(-0.004, 0.004), st.floats(0.020, 0.050))
@example(0.000205, 0.02447)               # near the fold: no closed-form solution near it
@example(0.0002, 0.035)                   # q1 at its offset: the bias alone bends it
def test_refined_round_trip_finds_the_joints_it_came_from(q1, q2):
    goal = REFINED.tip(q1, q2)
    result = REFINED.inverse(*goal, current=(q1, q2))
    assert result.reachable, result.reason
    assert result.tip_error <= REACHED_TOLERANCE
    for a, b in result.solutions:
        assert np.hypot(*(REFINED.tip(a, b) - goal)) <= REACHED_TOLERANCE
        assert -0.004 <= a <= 0.004 and 0.020 <= b <= 0.050
    assert abs(result.q1 - q1) < 1e-7 and abs(result.q2 - q2) < 1e-7


def test_the_refined_backbone_ends_at_the_tip_with_offsets_and_a_stretch():
    for q1, q2 in ((0.003, 0.03), (-0.0025, 0.0357), (0.0035, 0.021)):
        length = float(REFINED.centreline_length(q1))
        points = REFINED.backbone_at(q1, q2, [0.0, length])
        np.testing.assert_allclose(points[-1, :2], REFINED.tip(q1, q2), atol=1e-15)
        assert points[-1, 2] == pytest.approx(REFINED.tip_heading(q1, q2), abs=1e-14)
        np.testing.assert_allclose(points[0], (0.0, 0.0, 0.04), atol=1e-15)


def test_refined_unreachable_goal_gives_the_nearest_point_of_a_dense_search():
    goal = (0.0, 0.09)
    result = REFINED.inverse(*goal)
    assert not result.reachable and 'outside the workspace' in result.reason
    q1, q2 = np.meshgrid(np.linspace(-0.004, 0.004, 401), np.linspace(0.02, 0.05, 301))
    tips = REFINED.tip(q1, q2)
    dense = np.hypot(tips[..., 0] - goal[0], tips[..., 1] - goal[1]).min()
    assert result.tip_error <= dense + 1e-9
    assert result.tip_error == pytest.approx(np.hypot(*(np.array(result.nearest) - goal)))


def test_bad_refinements_are_refused_with_the_reason():
    with pytest.raises(ValueError, match='contact_loss must lie in'):
        CrossStripModel(contact_loss=1.0)
    with pytest.raises(ValueError, match='contact_length must be at least'):
        CrossStripModel(contact_loss=0.2, contact_length=1e-4)
    with pytest.raises(ValueError, match='friction_bias'):
        CrossStripModel(friction_bias=math.nan)
