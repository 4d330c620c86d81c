"""
The hysteresis dither of the paper: oscillate q1 about a set point before settling on it.

Friction at the crossover disc makes the strip distribute unevenly between the two sections;
Remirez & Webster oscillated q1 by +/-1 mm about each set point for about five cycles.
"""

from crossstrip_ros.validation import finite, limits
import numpy as np


def plan_dither(q1, q2, amplitude=0.001, cycles=5, q1_limits=(-0.004, 0.004),
                q2_amplitude=0.0, q2_limits=None):
    """
    Return the set points that dither q1 about (q1, q2) and then settle on it.

    The sequence is q1 + A, q1 - A repeated ``cycles`` times, then q1 itself; q2 is held, or
    moves with q1 by +/-``q2_amplitude`` (a bounded sweep: :func:`bounded_excursion`).
    Excursions beyond the limits are clipped to them (the set point itself must lie within).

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
    q2_amplitude : float
        The q2 excursion that goes with each q1 excursion (m; 0 holds q2).
    q2_limits : (float, float), optional
        Joint limits of q2 (m): q2 excursions beyond them are clipped.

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
    q2_amplitude = finite('q2_amplitude', q2_amplitude)
    q2_sequence = np.append(np.tile([q2 + q2_amplitude, q2 - q2_amplitude], int(cycles)), q2)
    if q2_limits is not None:
        q2_sequence = np.clip(q2_sequence, *limits('q2_limits', q2_limits))
    return np.column_stack((q1_sequence, q2_sequence))


Q2_EXCURSION_MAX = 0.005   # m: the most q2 moves in a bounded dither (the disc's own friction)


def _sweep(model, q1, q2, a1, a2, q1_limits):
    """Return how far the model tip leaves (q1, q2)'s tip at the excursions (m)."""
    low, high = q1_limits
    tip = np.asarray(model.tip(q1, q2))
    points = [(min(max(q1 + a1, low), high), q2 + a2), (min(max(q1 - a1, low), high), q2 - a2)]
    return max(float(np.hypot(*(np.asarray(model.tip(*p)) - tip))) for p in points)


def bounded_excursion(model, q1, q2, amplitude, max_sweep, q1_limits, q2_limits):
    """
    Return (q1 amplitude, q2 amplitude, sweep) of a dither whose tip stays within ``max_sweep``.

    ``max_sweep`` 0 keeps the paper's dither: q1 by ``amplitude``, q2 held. Otherwise q2 moves
    with q1 in the proportion that moves the model tip least (from the Jacobian; at most
    Q2_EXCURSION_MAX and within the q2 limits), and the q1 amplitude is the largest up to
    ``amplitude`` whose excursions keep the model tip within ``max_sweep`` of the goal's tip
    (judged by the forward kinematics, not the linearisation). The sweep is in metres.
    """
    if max_sweep <= 0.0:
        return amplitude, 0.0, _sweep(model, q1, q2, amplitude, 0.0, q1_limits)
    jacobian = np.asarray(model.tip_jacobian(q1, q2))
    by_q1, by_q2 = jacobian[:, 0], jacobian[:, 1]
    ratio = -float(by_q1 @ by_q2) / float(by_q2 @ by_q2) if by_q2 @ by_q2 > 0 else 0.0
    room = max(0.0, min(Q2_EXCURSION_MAX, q2 - q2_limits[0], q2_limits[1] - q2))

    def pair(a1):
        return a1, float(np.clip(ratio * a1, -room, room))

    if _sweep(model, q1, q2, *pair(amplitude), q1_limits) <= max_sweep:
        return (*pair(amplitude), _sweep(model, q1, q2, *pair(amplitude), q1_limits))
    low, high = 0.0, amplitude
    for _ in range(40):                 # bisection to well below a micrometre
        middle = 0.5 * (low + high)
        if _sweep(model, q1, q2, *pair(middle), q1_limits) <= max_sweep:
            low = middle
        else:
            high = middle
    return (*pair(low), _sweep(model, q1, q2, *pair(low), q1_limits))
