"""
The values of goal_status and the servo's diagnostics as text, to the precision they mean.

A KeyValue carries text, and ``repr`` of a float carries its binary noise ("q2
0.029457000000000004"). The drives count a micrometre (counts_per_meter 1e6): joints are given
to the micrometre, tip coordinates, errors and rates to a tenth of one (an error between two
micrometre poses is still worth its first decimal), and other figures to six significant digits.
Trailing zeros go, so a goal given as 0.038 reads 0.038.
"""

import math

JOINT_DECIMALS = 6
LENGTH_DECIMALS = 7
JOINT_KEYS = frozenset({'q1', 'q2', 'dither_amplitude', 'dither_q2_amplitude'})
LENGTH_KEYS = frozenset({'goal_x', 'goal_z', 'tip_error', 'measured_error', 'out_of_plane',
                         'q1_rate', 'q2_rate'})


def value_text(key, value):
    """Return ``value`` of ``key`` as KeyValue text: floats to the precision they mean."""
    if isinstance(value, bool) or not isinstance(value, float):
        return str(value)
    if not math.isfinite(value):
        return 'nan' if math.isnan(value) else ('inf' if value > 0 else '-inf')
    if key in JOINT_KEYS:
        return _decimals(value, JOINT_DECIMALS)
    if key in LENGTH_KEYS:
        return _decimals(value, LENGTH_DECIMALS)
    return f'{value:.6g}'


def _decimals(value, decimals):
    text = f'{value:.{decimals}f}'.rstrip('0').rstrip('.')
    return '0' if text in ('-0', '') else text
