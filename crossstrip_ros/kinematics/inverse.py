"""
Exact inverse kinematics of the crossed-strip robot.

Work in units of the robot length (L = 1) with k = kappa L. With the tip as the complex number
P = z + i x and zeta = exp(i k q2), the forward model reads

    e^{-ik} zeta^2 - 2 zeta + (1 + i k P) = 0.

For a goal G, a configuration exists at curvature k exactly when this quadratic in zeta has a
root on the unit circle. Conjugating it (zeta-bar = 1/zeta) and eliminating zeta^2 gives that
root in closed form, zeta = N / D, and the condition |zeta| = 1 becomes one smooth scalar
equation in k:

    f(k) = N^2 - |D|^2 = 0,   N = x - k |G|^2 / 2,
                               D = (x - (k/2) sinc^2(k/2)) + i (z - sinc k).

So the 2-D problem is a 1-D root search: bracket every root of f over the q1 limits on a grid
(sign changes of f, and of f' where a pair of roots near a fold shares a cell), polish each with
Anderson-Bjorck regula falsi, and read q2 off arg(zeta). No optimiser and no starting guess; a goal
outside the workspace falls through to a bounded nearest-point search.
"""

import cmath
from dataclasses import dataclass
import functools
import math

from crossstrip_ros.kinematics import arcs
from crossstrip_ros.kinematics.arcs import one_minus_sinc, one_minus_sinc_series, \
    SERIES_LIMIT, sinc_slope
import numpy as np

# A goal counts as reached when the model tip is this close (m).
REACHED_TOLERANCE = 1e-9
# Grid spacing of the root search, in k = kappa L (rad); f varies on a scale of ~1 rad.
_GRID_STEP = 0.05
_GRID_MIN_POINTS = 17
# Half-width of the dense grid about k = 0, in sqrt(w) (7.35 plus a margin; see _root_grid).
_SMALL_K_REACH = 9.0
_SMALL_K_POINTS = 64
# The nearest-point search (unreachable goals): samples (q2; k at least one per step in k),
# sampled basins refined, iterations.
_NEAREST_SAMPLES = 33
_NEAREST_K_STEP = 0.05
_NEAREST_BASINS = 3
_BRENT_ITERATIONS = 100
_WALK_MARGIN = 1e-6
_END_PROBE = 1e-7
# |f| this small at a limit, relative to its grid neighbour, puts a root on the limit.
_ON_LIMIT_RATIO = 1e-6
# Goals farther than this (in L) from the base are handled as far away (no root search).
_FAR_AWAY = 1e3
# A root of the quadratic in zeta this close to the unit circle is a crossover candidate.
_UNIT_CIRCLE_SLACK = 1e-3
_SAME_ANGLE = 1e-6
# A crossover this close (in L) outside its limit is rounding: clipped, then polished.
_LIMIT_SLACK = 1e-6


@dataclass(frozen=True)
class IKSolution:
    """
    The result of :meth:`CrossStripModel.inverse`.

    Attributes
    ----------
    q1, q2 : float
        The chosen joints (m): a solution when ``reachable``, else the joints of ``nearest``.
    reachable : bool
        Whether the goal is reached within 1e-9 m inside the joint limits.
    tip_error : float
        Distance from the model tip at (q1, q2) to the goal (m).
    nearest : tuple of float or None
        When unreachable, the nearest reachable tip point (x, z) (m); else None.
    solutions : tuple of (q1, q2)
        Every solution inside the limits, nearest to ``current`` first (empty if unreachable).
    reason : str
        Empty when reachable, else why not, with the nearest point and its distance.

    """

    q1: float
    q2: float
    reachable: bool
    tip_error: float
    nearest: tuple = None
    solutions: tuple = ()
    reason: str = ''


def _residual(k, x, w, rho2):
    """
    Return f(k) = N^2 - |D|^2 (module docstring) for a scalar k.

    Near the straight robot f is O(k^4) while its parts are O(1), so f is written with the
    goal's w = 1 - z and with 1 - sinc as primitives: it never subtracts nearly equal numbers.
    """
    half = 0.5 * k
    m = one_minus_sinc(half)
    s = 1.0 - m
    c = one_minus_sinc(k) - w
    return -half * (x * x + (m - w) * (2.0 - w - m)) * (2.0 * x - half * (rho2 + s * s)) - c * c


def _residual_slope(k, x, w, rho2):
    """Return df/dk for a scalar k."""
    half = 0.5 * k
    m = one_minus_sinc(half)
    dm, dm_k = 0.5 * sinc_slope(half), sinc_slope(k)
    s = 1.0 - m
    bend = x * x + (m - w) * (2.0 - w - m)
    b = 2.0 * x - half * (rho2 + s * s)
    da = -0.5 * bend - half * dm * (2.0 - 2.0 * m)
    db = -0.5 * (rho2 + s * s) + 2.0 * half * s * dm
    return da * b - half * bend * db - 2.0 * (one_minus_sinc(k) - w) * dm_k


def _residual_array(k, x, w, rho2):
    """Return f over an array of k (the vectorised twin of _residual, for the grid)."""
    half = 0.5 * k
    small = np.abs(k) < SERIES_LIMIT
    safe_half = np.where(small, 1.0, half)
    sinc_half = np.sin(safe_half) / safe_half
    m = 1.0 - sinc_half
    c = 1.0 - sinc_half * np.cos(safe_half)  # 1 - sin(k)/k, as sin k = 2 sin(k/2) cos(k/2)
    if small.any():
        m = np.where(small, one_minus_sinc_series(half * half), m)
        c = np.where(small, one_minus_sinc_series(k * k), c)
    c -= w
    s = 1.0 - m
    return -half * (x * x + (m - w) * (2.0 - w - m)) * (2.0 * x - half * (rho2 + s * s)) - c * c


def _zeta_denominator(k, x, w):
    """Return D (module docstring); N / D = exp(i k q2) on a root of f."""
    half = 0.5 * k
    s = 1.0 - one_minus_sinc(half)
    return complex(x - half * s * s, one_minus_sinc(k) - w)


def _bracketed_root(fun, a, fa, b, fb, tolerance=1e-15):
    """
    Return the root of fun in [a, b] (fa, fb of opposite sign): Anderson-Bjorck regula falsi.

    Superlinear like the secant method, yet never leaves the bracket. ``tolerance`` is absolute
    in k: 1e-15 moves the tip by less than 1e-15 L.
    """
    for _ in range(60):
        c = b - fb * (b - a) / (fb - fa)
        fc = fun(c)
        if fc == 0.0 or abs(c - b) <= tolerance:
            return c
        if fc * fb < 0.0:
            a, fa = b, fb
        else:
            shrink = 1.0 - fc / fb
            fa *= shrink if shrink > 0.0 else 0.5
        b, fb = c, fc
    return b


@functools.lru_cache(maxsize=16)
def _coarse_grid(k_lo, k_hi):
    count = max(_GRID_MIN_POINTS, int(math.ceil((k_hi - k_lo) / _GRID_STEP)) + 1)
    return np.linspace(k_lo, k_hi, count)


_UNIT_DENSE_GRID = np.linspace(0.0, 1.0, _SMALL_K_POINTS)


def _root_grid(k_lo, k_hi, w):
    """
    Return the sample points of the root search over [k_lo, k_hi], in increasing order.

    Near the straight robot f is a quartic in k whose roots all lie at the scale sqrt(w): a
    tip that drops w = 1 - z below L needs |k| <= sqrt(w / min G) = 7.35 sqrt(w), with
    G(q2) = integral of g(s)^2 >= 1/27. Those roots can be far closer together than the
    coarse step, so that neighbourhood of k = 0 gets a dense grid of its own.
    """
    coarse = _coarse_grid(k_lo, k_hi)
    reach = _SMALL_K_REACH * math.sqrt(abs(w))
    lo, hi = max(k_lo, -reach), min(k_hi, reach)
    if hi <= lo:
        return coarse
    below, above = np.searchsorted(coarse, (lo, hi), side='left')
    return np.concatenate((coarse[:below], lo + (hi - lo) * _UNIT_DENSE_GRID,
                           coarse[above:][coarse[above:] > hi]))


def _roots(k_lo, k_hi, x, w, stretch=0.0):
    """
    Return every root of f on [k_lo, k_hi] for the goal (x, z = 1 - w).

    Returns a list of (k, near_fold): near_fold marks the roots found in pairs inside one grid
    cell, where the map folds and two crossovers may share one curvature.

    With a length change (``stretch`` = c, the robot's length is (1 + c k) L), the goal is
    measured in the length of each curvature: x / (1 + c k), and so on; f stays one function
    of k.
    """
    rho2 = x * x + (1.0 - w) ** 2

    if stretch == 0.0:
        def fun(k):
            return _residual(k, x, w, rho2)

        def slope(k):
            return _residual_slope(k, x, w, rho2)
    else:
        def fun(k):
            return _residual(k, *_stretched(k, x, w, stretch))

        def slope(k):
            step = 1e-7 * max(1.0, abs(k))
            return (fun(k + step) - fun(k - step)) / (2.0 * step)

    if k_hi <= k_lo:
        return [(k_lo, True)]   # q1 is fixed: its one curvature is the candidate
    grid_array = _root_grid(k_lo, k_hi, w)
    if stretch == 0.0:
        values_array = _residual_array(grid_array, x, w, rho2)
    else:
        values_array = _residual_array(grid_array, *_stretched(grid_array, x, w, stretch))
    grid, values = grid_array.tolist(), values_array.tolist()
    roots = [(k, False) for k, f in zip(grid, values) if f == 0.0]
    product = values_array[:-1] * values_array[1:]
    for i in np.flatnonzero(product < 0.0).tolist():
        roots.append((_bracketed_root(fun, grid[i], values[i], grid[i + 1], values[i + 1]),
                      False))
    # Two roots close together (a goal near a fold of the map) can share a grid cell: f then
    # keeps its sign but has an extremum between the grid points that reaches past zero. Each
    # same-sign local minimum of |f| on the grid brackets such an extremum; locate it (a root of
    # f') and let its value decide.
    magnitude = np.abs(values_array)
    dips = ((product[:-1] > 0.0) & (product[1:] > 0.0)
            & (magnitude[1:-1] <= magnitude[:-2]) & (magnitude[1:-1] <= magnitude[2:]))
    spans = [(i, i + 2) for i in np.flatnonzero(dips).tolist()]
    for end, inner in ((0, 1), (len(grid) - 1, len(grid) - 2)):
        # |f| falling toward a limit means a root on the limit itself (a goal reached at q1 =
        # its limit, where rounding may hide the sign change) or a dip cut in half by it.
        if magnitude[end] <= _ON_LIMIT_RATIO * magnitude[inner]:
            roots.append((grid[end], True))
        cell = min(end, inner)
        if product[cell] > 0.0 and magnitude[end] < magnitude[inner]:
            spans.append((cell, cell + 1))
    for i, j in spans:
        a, b = grid[i], grid[j]
        slope_a, slope_b = slope(a), slope(b)
        if slope_a * slope_b >= 0.0:
            continue
        k_ext = _bracketed_root(slope, a, slope_a, b, slope_b)
        f_ext = fun(k_ext)
        if f_ext * values[i] < 0.0:
            roots.append((_bracketed_root(fun, a, values[i], k_ext, f_ext), True))
            roots.append((_bracketed_root(fun, k_ext, f_ext, b, values[j]), True))
        elif f_ext == 0.0:
            roots.append((k_ext, True))
    return roots


def _stretched(k, x, w, stretch):
    """Return (x, w, rho2) of the goal in units of the length at curvature k."""
    scale = 1.0 + stretch * k
    x_k, w_k = x / scale, (w + stretch * k) / scale      # w_k = 1 - z / scale, no cancellation
    return x_k, w_k, x_k * x_k + (1.0 - w_k) ** 2


def _crossovers(k, x, w, q2_lo, q2_hi, near_fold=True):
    """Return the crossover positions q2 (in L) putting the tip on the goal at curvature k != 0."""
    angles = []
    d = _zeta_denominator(k, x, w)
    if d != 0.0:
        angles.append(cmath.phase((x - 0.5 * k * (x * x + (1.0 - w) ** 2)) / d))
    # On a fold of the map both roots of the quadratic lie on the unit circle and N / D is
    # 0 / 0; near one it is inaccurate. So the quadratic's own roots near the unit circle are
    # candidates too (e^{-ik} zeta^2 - 2 zeta + 1 + ik P = 0; P = z + i x).
    rotation = cmath.exp(1j * k)
    root = cmath.sqrt(1.0 - (1.0 + 1j * k * complex(1.0 - w, x)) / rotation)
    for zeta in (rotation * (1.0 + root), rotation * (1.0 - root)) if near_fold else ():
        if abs(abs(zeta) - 1.0) < _UNIT_CIRCLE_SLACK:
            angle = cmath.phase(zeta)
            # One of them is N / D's root, found more accurately there: keep the other.
            if all(abs(cmath.exp(1j * angle) - cmath.exp(1j * a)) > _SAME_ANGLE
                   for a in angles):
                angles.append(angle)
    candidates = []
    bounds = sorted((k * (q2_lo - _LIMIT_SLACK), k * (q2_hi + _LIMIT_SLACK)))
    for angle in angles:
        first = math.ceil((bounds[0] - angle) / (2.0 * math.pi))
        last = math.floor((bounds[1] - angle) / (2.0 * math.pi))
        candidates += [min(max((angle + 2.0 * math.pi * m) / k, q2_lo), q2_hi)
                       for m in range(first, last + 1)]
    return candidates


def _scaled_tip(k, u, stretch):
    """Return the tip (in L) at curvature k and crossover u = q2 / L, length (1 + c k) L."""
    scale = 1.0 + stretch * k
    return scale * arcs.tip_scalar(k, u / scale, 1.0)


def _scaled_partials(k, u, stretch):
    """Return (dT/dk, dT/du) of :func:`_scaled_tip`."""
    scale = 1.0 + stretch * k
    d_k, d_q2 = arcs.tip_partials(k, u / scale, 1.0)
    d_k, d_q2 = complex(d_k), complex(d_q2)
    tip = arcs.tip_scalar(k, u / scale, 1.0)
    return (stretch * tip + scale * d_k - (u * stretch / scale) * d_q2, d_q2)


def _polish(k, q2, goal, k_lim, q2_lim, steps=12, stretch=0.0):
    """Refine (k, q2 / L) by Newton steps inside the limits, halving any that do not help."""
    error = abs(_scaled_tip(k, q2, stretch) - goal)
    for _ in range(steps):
        if error <= 1e-15:
            break
        d_k, d_q2 = _scaled_partials(k, q2, stretch)
        jac = np.array([[d_k.real, d_q2.real], [d_k.imag, d_q2.imag]])
        r = _scaled_tip(k, q2, stretch) - goal
        step = np.linalg.lstsq(jac, [-r.real, -r.imag], rcond=1e-14)[0]
        for _ in range(8):          # backtracking: near a fold the full step overshoots
            k_new = min(max(k + step[0], k_lim[0]), k_lim[1])
            q2_new = min(max(q2 + step[1], q2_lim[0]), q2_lim[1])
            new_error = abs(_scaled_tip(k_new, q2_new, stretch) - goal)
            if new_error < error:
                break
            step = 0.5 * step
        else:
            break
        k, q2, error = k_new, q2_new, new_error
    return k, q2, error


def _brent_min(fun, a, b, tolerance=1e-9):
    """Return (x, fun(x)) at the minimum of fun on [a, b]: Brent's parabolic/golden search."""
    golden = 0.5 * (3.0 - math.sqrt(5.0))
    x = w = v = a + golden * (b - a)
    fx = fw = fv = fun(x)
    step = previous = 0.0
    for _ in range(_BRENT_ITERATIONS):
        middle = 0.5 * (a + b)
        tol = tolerance
        if abs(x - middle) <= 2.0 * tol - 0.5 * (b - a):
            break
        parabolic = False
        if abs(previous) > tol:
            r = (x - w) * (fx - fv)
            q = (x - v) * (fx - fw)
            p = (x - v) * q - (x - w) * r
            q = 2.0 * (q - r)
            if q > 0.0:
                p = -p
            q = abs(q)
            if abs(p) < abs(0.5 * q * previous) and q * (a - x) < p < q * (b - x):
                previous, step = step, p / q
                parabolic = True
                if (x + step) - a < 2.0 * tol or b - (x + step) < 2.0 * tol:
                    step = tol if x < middle else -tol
        if not parabolic:
            previous = (b - x) if x < middle else (a - x)
            step = golden * previous
        u = x + (step if abs(step) >= tol else (tol if step > 0.0 else -tol))
        fu = fun(u)
        if fu <= fx:
            if u < x:
                b = x
            else:
                a = x
            v, fv, w, fw, x, fx = w, fw, x, fx, u, fu
        else:
            if u < x:
                a = u
            else:
                b = u
            if fu <= fw or w == x:
                v, fv, w, fw = w, fw, u, fu
            elif fu <= fv or v == x or v == w:
                v, fv = u, fu
    return x, fx


def _local_minima(values):
    """Return the indices of the local minima of a 1-D array (ends included), best first."""
    padded = np.concatenate(([np.inf], values, [np.inf]))
    flat = np.flatnonzero((values <= padded[:-2]) & (values <= padded[2:]))
    return flat[np.argsort(values[flat])].tolist()


def _nearest_on_segment(distance_of, grid, values):
    """
    Return (x, distance) minimising distance_of over the sampled interval ``grid``.

    The best sampled local minima are each refined by Brent's method between their neighbours;
    a minimum that lands on the edge of its bracket (the samples misplaced the basin) walks on
    to the next cell. A minimum at an end of the interval (a joint limit) is taken exactly.
    """
    best_x, best = grid[0], math.inf
    last = len(grid) - 1
    for i in _local_minima(values)[:_NEAREST_BASINS]:
        for _ in range(last + 1):
            if i in (0, last):
                x, value = grid[i], distance_of(grid[i])
                if last == 0:
                    break
                end, inward = grid[i], grid[1 if i == 0 else last - 1]
                if value <= distance_of(end + _END_PROBE * (inward - end)):
                    break
                lo, hi = min(end, inward), max(end, inward)
            else:
                lo, hi = grid[i - 1], grid[i + 1]
            x, value = _brent_min(distance_of, lo, hi)
            if x - lo < _WALK_MARGIN * (hi - lo) and i > 0 and lo != grid[0]:
                i -= 1
            elif hi - x < _WALK_MARGIN * (hi - lo) and i < last and hi != grid[last]:
                i += 1
            else:
                break
        if value < best:
            best_x, best = x, value
    return best_x, best


def _nearest(goal, k_lim, q2_lim, stretch=0.0):
    """
    Return (k, q2, distance) of the reachable point nearest the goal.

    That point lies on an edge of the joint box or on a fold of the map, where Gauss-Newton
    crawls (a large-residual, near-singular problem). So the 2-D search is nested 1-D ones:
    the distance D(k) of the fixed-curvature arc from the goal, minimised over q2 by sampling
    and Brent's method, is itself minimised over k the same way.
    """
    k_count = max(_NEAREST_SAMPLES, int(math.ceil((k_lim[1] - k_lim[0]) / _NEAREST_K_STEP)) + 1)
    k_grid = np.linspace(k_lim[0], k_lim[1], k_count if k_lim[1] > k_lim[0] else 1)
    q2_grid = np.linspace(q2_lim[0], q2_lim[1], _NEAREST_SAMPLES if q2_lim[1] > q2_lim[0] else 1)

    def tips(k, u):
        scale = 1.0 + stretch * k
        return scale * arcs.tip_complex(k, u / scale, 1.0)

    table = np.abs(tips(k_grid[:, None], q2_grid[None, :]) - goal)

    def arc_distance(k):
        values = np.abs(tips(k, q2_grid) - goal)
        return _nearest_on_segment(lambda q2: abs(_scaled_tip(k, q2, stretch) - goal), q2_grid,
                                   values)

    k, _ = _nearest_on_segment(lambda k: arc_distance(k)[1], k_grid, table.min(axis=1))
    q2, distance = arc_distance(k)
    return k, q2, distance


def solve(goal, length, diameter, q1_limits, q2_limits, current, length_change=0.0,
          q1_offset=0.0, q2_offset=0.0, base_rotation=0.0):
    """
    Solve the inverse kinematics; see :meth:`CrossStripModel.inverse`.

    Internally lengths are in units of L and q1 is the curvature k = kappa L' = 2 (q1 - q1_offset)
    / d, whatever the length L' = L + length_change (q1 - q1_offset); q2 is u = (q2 - q2_offset)
    / L. A base rotation turns the goal back into the unturned robot's frame first.
    """
    turn = cmath.exp(1j * base_rotation)
    target = complex(goal[1], goal[0]) / length / turn
    x, z = target.imag, target.real
    w = 1.0 - z
    to_k = 2.0 / diameter
    stretch = length_change * diameter / (2.0 * length)      # L' / L = 1 + stretch k
    k_lim = ((q1_limits[0] - q1_offset) * to_k, (q1_limits[1] - q1_offset) * to_k)
    q2_lim = ((q2_limits[0] - q2_offset) / length, (q2_limits[1] - q2_offset) / length)
    tolerance = REACHED_TOLERANCE / length

    def joints(k, u):
        return k / to_k + q1_offset, u * length + q2_offset

    far = math.hypot(x, z) > _FAR_AWAY
    if far:
        # No point of the robot is farther than its length from the base: skip the roots (and
        # their overflow) and look for the nearest point from a goal moved in, on its bearing.
        target = target * (_FAR_AWAY / abs(target))
    found = []
    straight_error = abs(1.0 - target)
    if k_lim[0] <= 0.0 <= k_lim[1] and straight_error <= tolerance:
        # The straight robot reaches the goal; q2 has no effect there, so it stays put.
        found.append((q1_offset, min(max(current[1], q2_limits[0]), q2_limits[1]),
                      straight_error * length))
    for k, near_fold in [] if far else _roots(k_lim[0], k_lim[1], x, w, stretch):
        if k == 0.0:
            continue
        scale = 1.0 + stretch * k
        x_k, w_k, _ = _stretched(k, x, w, stretch) if stretch else (x, w, None)
        for q2 in _crossovers(k, x_k, w_k, q2_lim[0] / scale, q2_lim[1] / scale, near_fold):
            u = min(max(q2 * scale, q2_lim[0]), q2_lim[1])
            error = abs(_scaled_tip(k, u, stretch) - target)
            if error > 1e-13:
                k, u, error = _polish(k, u, target, k_lim, q2_lim, stretch=stretch)
            if error <= tolerance:
                found.append((*joints(k, u), error * length))
    if not found:
        k, u, distance = _nearest(target, k_lim, q2_lim, stretch)
        if distance <= tolerance:
            found.append((*joints(k, u), distance * length))
        else:
            tip = _scaled_tip(k, u, stretch) * turn
            nearest = (float(tip.imag * length), float(tip.real * length))
            # In metres directly: a far goal (1e308 m) over the length would overflow to inf.
            distance = math.hypot(goal[0] - nearest[0], goal[1] - nearest[1])
            return unreachable(goal, joints(k, u), nearest, distance, q1_limits, q2_limits)
    return nearest_first(found, current)


def unreachable(goal, joints, nearest, distance, q1_limits, q2_limits):
    """Return the IKSolution of a goal outside the workspace: the nearest point, and why."""
    reason = (f'goal (x={goal[0]:.6g}, z={goal[1]:.6g}) m is outside the workspace '
              f'within q1 {list(q1_limits)} m, q2 {list(q2_limits)} m; nearest reachable '
              f'tip (x={nearest[0]:.6g}, z={nearest[1]:.6g}) m is {distance:.6g} m away')
    return IKSolution(q1=float(joints[0]), q2=float(joints[1]), reachable=False,
                      tip_error=float(distance), nearest=nearest, reason=reason)


def nearest_first(found, current, tolerance=1e-9):
    """Return the IKSolution of (q1, q2, error) solutions: distinct, nearest ``current`` first."""
    found = _distinct(found, tolerance)
    found.sort(key=lambda s: math.hypot(s[0] - current[0], s[1] - current[1]))
    q1, q2, error = found[0]
    return IKSolution(q1=float(q1), q2=float(q2), reachable=True, tip_error=float(error),
                      solutions=tuple((float(s[0]), float(s[1])) for s in found))


def _distinct(solutions, tolerance=1e-9):
    """Drop solutions that repeat an earlier one (a root found twice)."""
    kept = []
    for s in solutions:
        if all(abs(s[0] - t[0]) > tolerance or abs(s[1] - t[1]) > tolerance for t in kept):
            kept.append(s)
    return kept
