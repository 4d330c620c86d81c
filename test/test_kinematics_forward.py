"""Forward kinematics, Jacobian, backbone and workspace against hand-derived values."""

import math

from crossstrip_ros.kinematics import CrossStripModel
from crossstrip_testing.numeric import numeric_jacobian
from hypothesis import given, settings
from hypothesis import strategies as st
import numpy as np
import pytest

L = 0.078
D = 0.004
MODEL = CrossStripModel(length=L, sheath_inner_diameter=D)
# q1 = 2 mm gives kappa L = 2 q1 / d = 1 rad exactly: convenient for hand values.
Q1_ONE_RADIAN = 0.002
KAPPA_ONE_RADIAN = 1.0 / L

q1s = st.floats(-0.004, 0.004)
q2s = st.floats(0.0, L)


def test_curvature_is_paper_eq4():
    # kappa = 2 q1 / (d L): 2 * 0.002 / (0.004 * 0.078) = 12.8205... 1/m
    assert MODEL.curvature(Q1_ONE_RADIAN) == pytest.approx(12.820512820512821, rel=1e-15)
    assert MODEL.insertion(MODEL.curvature(0.0031)) == pytest.approx(0.0031, rel=1e-15)


@pytest.mark.parametrize('q2', [0.0, 0.02, 0.039, 0.05, L])
def test_straight_robot_reaches_length_along_z(q2):
    assert MODEL.tip(0.0, q2).tolist() == [0.0, L]
    assert MODEL.tip_heading(0.0, q2) == 0.0
    backbone = MODEL.backbone(0.0, q2, 5)
    np.testing.assert_allclose(backbone, [[0, s, 0] for s in np.linspace(0, L, 5)], atol=1e-18)


def test_whole_robot_as_section_one_is_a_single_arc():
    # q2 = L: one arc of curvature +kappa, angle 1 rad: (r (1 - cos 1), r sin 1).
    r = 1.0 / KAPPA_ONE_RADIAN
    np.testing.assert_allclose(MODEL.tip(Q1_ONE_RADIAN, L),
                               [r * (1 - math.cos(1.0)), r * math.sin(1.0)], rtol=1e-14)
    assert MODEL.tip_heading(Q1_ONE_RADIAN, L) == pytest.approx(1.0, rel=1e-14)


def test_whole_robot_as_section_two_bends_the_other_way():
    # q2 = 0: one arc of curvature -kappa, so q1 > 0 bends the tip toward -x.
    r = 1.0 / KAPPA_ONE_RADIAN
    np.testing.assert_allclose(MODEL.tip(Q1_ONE_RADIAN, 0.0),
                               [-r * (1 - math.cos(1.0)), r * math.sin(1.0)], rtol=1e-14)
    assert MODEL.tip_heading(Q1_ONE_RADIAN, 0.0) == pytest.approx(-1.0, rel=1e-14)


def test_crossover_at_half_length_gives_a_symmetric_s_curve():
    # Two arcs of 0.5 rad each: the tip heading is back to 0, x = 2 r (1 - cos 0.5),
    # z = 2 r sin 0.5; the crossover point is the end of the first arc.
    r = 1.0 / KAPPA_ONE_RADIAN
    np.testing.assert_allclose(MODEL.tip(Q1_ONE_RADIAN, L / 2),
                               [2 * r * (1 - math.cos(0.5)), 2 * r * math.sin(0.5)], rtol=1e-14)
    assert MODEL.tip_heading(Q1_ONE_RADIAN, L / 2) == pytest.approx(0.0, abs=1e-15)
    backbone = MODEL.backbone(Q1_ONE_RADIAN, L / 2, 3)
    np.testing.assert_allclose(backbone[1], [r * (1 - math.cos(0.5)), r * math.sin(0.5), 0.5],
                               rtol=1e-14)


def test_proximal_section_bends_toward_plus_x_for_positive_q1():
    first_point = MODEL.backbone(0.003, 0.04, 50)[1]
    assert first_point[0] > 0.0 and first_point[2] > 0.0


@settings(max_examples=200, deadline=None)
@given(q1s, q2s)
def test_negating_q1_mirrors_x(q1, q2):
    x, z = MODEL.tip(q1, q2)
    mirrored = MODEL.tip(-q1, q2)
    assert mirrored[0] == pytest.approx(-x, abs=1e-17)
    assert mirrored[1] == pytest.approx(z, abs=1e-17)
    assert MODEL.tip_heading(-q1, q2) == pytest.approx(-MODEL.tip_heading(q1, q2), abs=1e-16)


def test_workspace_extents_match_paper_fig4():
    # Fig. 4 (q1 in [-4, 4] mm, q2 in [20, 50] mm): x spans about -50 ... 50 mm, z about
    # 54 ... 78 mm. The extreme x is at q1 = 4 mm, q2 = 50 mm (kappa L = 2, a = 1.282 rad):
    # x = L (1 - 2 cos a + cos(2 a - 2)) / 2 = 49.747 mm, z = L (2 sin a - sin(2a - 2)) / 2.
    _, _, tips = MODEL.workspace(n1=81, n2=61)
    a = 2.0 * 0.050 / L
    assert tips[..., 0].max() == pytest.approx(L * (1 - 2 * math.cos(a) + math.cos(2 * a - 2)) / 2,
                                               rel=1e-12)
    assert tips[..., 0].max() == pytest.approx(0.049747, abs=1e-6)
    assert tips[..., 0].min() == pytest.approx(-tips[..., 0].max(), rel=1e-14)
    assert tips[..., 1].min() == pytest.approx(L * (2 * math.sin(a) - math.sin(2 * a - 2)) / 2,
                                               rel=1e-12)
    assert tips[..., 1].max() == pytest.approx(L, rel=1e-15)


def test_arrays_broadcast():
    q1 = np.linspace(-0.004, 0.004, 3)[:, None]
    q2 = np.linspace(0.02, 0.05, 4)[None, :]
    tips = MODEL.tip(q1, q2)
    assert tips.shape == (3, 4, 2)
    assert tips[2, 1].tolist() == MODEL.tip(0.004, q2[0, 1]).tolist()
    assert MODEL.tip_jacobian(q1, q2).shape == (3, 4, 2, 2)
    assert MODEL.tip_heading(q1, q2).shape == (3, 4)


def test_smooth_through_straight():
    # Near q1 = 0 the tip moves with the slope of the Jacobian (no 0/0 anywhere): x is odd in
    # q1 with slope L^2 (2 q2 - q2^2 / L - L / 2) kappa'(q1) / L^2, z is even.
    for q2 in (0.02, 0.035, 0.05):
        slope = MODEL.tip_jacobian(0.0, q2)[:, 0]
        hand = 2.0 / (D * L) * (2 * q2 * L - q2 ** 2 - L ** 2 / 2)
        assert slope.tolist() == pytest.approx([hand, 0.0], rel=1e-14, abs=1e-18)
        for eps in (1e-12, 1e-9, 1e-7):
            central = (MODEL.tip(eps, q2) - MODEL.tip(-eps, q2)) / (2 * eps)
            np.testing.assert_allclose(central, slope, rtol=1e-6, atol=1e-12)
    # At q1 = 0 the crossover has no effect: the q2 column vanishes.
    assert np.all(MODEL.tip_jacobian(0.0, 0.03)[:, 1] == 0.0)


@settings(max_examples=300, deadline=None)
@given(q1s, st.floats(0.001, L - 0.001))
def test_jacobian_matches_finite_differences(q1, q2):
    np.testing.assert_allclose(MODEL.tip_jacobian(q1, q2), numeric_jacobian(MODEL, q1, q2),
                               rtol=1e-5, atol=1e-7)


@settings(max_examples=100, deadline=None)
@given(q1s, st.floats(0.0, L), st.integers(2, 200))
def test_backbone_is_equally_spaced_and_ends_at_the_tip(q1, q2, n):
    backbone = MODEL.backbone(q1, q2, n)
    assert backbone.shape == (n, 3)
    assert backbone[0].tolist() == [0.0, 0.0, 0.0]
    np.testing.assert_allclose(backbone[-1, :2], MODEL.tip(q1, q2), atol=1e-15)
    assert backbone[-1, 2] == pytest.approx(MODEL.tip_heading(q1, q2), abs=1e-14)
    # Consecutive points are chords of equal arcs ds: |chord| = ds sinc(kappa ds / 2).
    ds = L / (n - 1)
    chords = np.hypot(*np.diff(backbone[:, :2], axis=0).T)
    kappa = float(MODEL.curvature(q1))
    assert np.all(chords <= ds * (1 + 1e-12))
    assert np.all(chords >= ds * math.cos(abs(kappa) * ds / 2) - 1e-15)


def test_backbone_tangent_is_continuous_at_the_crossover():
    backbone = MODEL.backbone(0.003, 0.039, 3)   # the middle point is the crossover itself
    kappa = float(MODEL.curvature(0.003))
    assert backbone[1, 2] == pytest.approx(kappa * 0.039, rel=1e-14)


@pytest.mark.parametrize('call', [
    lambda: MODEL.tip(float('nan'), 0.03),
    lambda: MODEL.tip(0.001, float('inf')),
    lambda: MODEL.tip(0.001, -0.001),
    lambda: MODEL.tip(0.001, L + 1e-6),
    lambda: MODEL.tip_jacobian(np.array([0.0, np.nan]), 0.03),
    lambda: MODEL.backbone(0.001, 0.03, 1),
    lambda: MODEL.backbone(np.array([0.001, 0.002]), 0.03, 10),
    lambda: CrossStripModel(length=0.0),
    lambda: CrossStripModel(sheath_inner_diameter=float('nan')),
])
def test_bad_input_raises_value_error(call):
    with pytest.raises(ValueError):
        call()
