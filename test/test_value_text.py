"""goal_status values as text: no binary noise, joints to the micrometre, the rest to 0.1 um."""

from crossstrip_ros.nodes.value_text import value_text
import pytest


@pytest.mark.parametrize('key, value, text', [
    ('q2', 0.029457000000000004, '0.029457'),        # the noise a user saw in the issue
    ('q1', -0.0012344999, '-0.001234'),              # to the micrometre the drives count
    ('q1', 0.0, '0'),
    ('q1', -1e-9, '0'),                              # no '-0'
    ('dither_amplitude', 0.001, '0.001'),
    ('goal_x', 0.038, '0.038'),                      # as the user gave it
    ('tip_error', 1.2345678901e-07, '0.0000001'),
    ('tip_error', 3e-13, '0'),
    ('measured_error', 0.00012349, '0.0001235'),
    ('q1_rate', -0.0100000000001, '-0.01'),
    ('smallest_singular_value', 0.123456789, '0.123457'),
    ('tip_error', float('nan'), 'nan'),
    ('iterations', 3, '3'),
    ('path', 'straight', 'straight'),
    ('feedback', True, 'True'),
])
def test_a_value_is_given_to_the_precision_it_means(key, value, text):
    assert value_text(key, value) == text
