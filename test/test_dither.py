"""The dither planner: +A, -A repeated, then the set point; clipped to the q1 limits."""

from crossstrip_ros.trajectory.dither import plan_dither
import numpy as np
import pytest


def test_five_cycles_of_one_millimetre_then_the_set_point():
    plan = plan_dither(0.001, 0.03)
    expected_q1 = [0.002, 0.0] * 5 + [0.001]
    np.testing.assert_allclose(plan[:, 0], expected_q1, atol=1e-18)
    assert plan.shape == (11, 2)
    assert np.all(plan[:, 1] == 0.03)
    assert plan[-1].tolist() == [0.001, 0.03]


def test_excursions_are_clipped_to_the_limits():
    plan = plan_dither(0.0035, 0.04, amplitude=0.001, cycles=2)
    assert plan[:, 0].tolist() == pytest.approx([0.004, 0.0025, 0.004, 0.0025, 0.0035])
    plan = plan_dither(-0.004, 0.04, cycles=1)
    assert plan[:, 0].tolist() == pytest.approx([-0.003, -0.004, -0.004])


def test_no_cycles_or_no_amplitude():
    assert plan_dither(0.001, 0.03, cycles=0).tolist() == [[0.001, 0.03]]
    assert plan_dither(0.001, 0.03, amplitude=0.0, cycles=1).tolist() == [[0.001, 0.03]] * 3


@pytest.mark.parametrize('kwargs', [
    {'q1': float('nan'), 'q2': 0.03},
    {'q1': 0.0, 'q2': float('inf')},
    {'q1': 0.0, 'q2': 0.03, 'amplitude': -0.001},
    {'q1': 0.0, 'q2': 0.03, 'cycles': 2.5},
    {'q1': 0.0, 'q2': 0.03, 'cycles': -1},
    {'q1': 0.0, 'q2': 0.03, 'cycles': True},
    {'q1': 0.005, 'q2': 0.03},
])
def test_bad_input_raises_value_error(kwargs):
    with pytest.raises(ValueError):
        plan_dither(**kwargs)
