"""
The hysteresis dither of the paper: oscillate q1 about a set point before settling on it.

Friction at the crossover disc makes the strip distribute unevenly between the two sections;
Remirez & Webster oscillated q1 by +/-1 mm about each set point for about five cycles.
"""

from crossstrip_ros.validation import finite, limits
import numpy as np


def plan_dither(q1, q2, amplitude=0.001, cycles=5, q1_limits=(-0.004, 0.004)):
    """
    Return the set points that dither q1 about (q1, q2) and then settle on it.

    The sequence is q1 + A, q1 - A repeated ``cycles`` times, then q1 itself; q2 is held.
    Excursions beyond the q1 limits are clipped to them (the set point itself must lie within).

    Parameters
    ----------
    q1, q2 : float
        The set point (m).
    amplitude : float
        Dither amplitude A (m), >= 0.
    cycles : int
        Number of +A/-A cycles, >= 0.
    q1_limits : (float, float)
        Joint limits of q1 (m).

    Returns
    -------
    ndarray, shape (2 * cycles + 1, 2)
        Rows of (q1, q2) in the order the trajectory node sends them.

    """
    q1, q2, amplitude = finite('q1', q1), finite('q2', q2), finite('amplitude', amplitude)
    if amplitude < 0.0:
        raise ValueError(f'amplitude must be >= 0, got {amplitude!r}')
    if isinstance(cycles, bool) or not isinstance(cycles, (int, np.integer)) or cycles < 0:
        raise ValueError(f'cycles must be an integer >= 0, got {cycles!r}')
    low, high = limits('q1_limits', q1_limits)
    if not low <= q1 <= high:
        raise ValueError(f'set point q1={q1!r} m lies outside q1_limits [{low}, {high}] m')
    excursions = np.tile([q1 + amplitude, q1 - amplitude], int(cycles))
    q1_sequence = np.append(np.clip(excursions, low, high), q1)
    return np.column_stack((q1_sequence, np.full(q1_sequence.shape, q2)))
