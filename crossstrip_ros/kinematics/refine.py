"""
Inverse kinematics of refined sections: the paper's closed-form solutions, polished.

A calibration's friction bias and contact loss move the tip by a few millimetres at most, so
each solution of the refined model lies next to one of the equal arcs' (found exactly by
:mod:`~crossstrip_ros.kinematics.inverse`). Each is polished by Newton's method on the
refined model within the joint limits. A goal that no polished solution reaches is looked for
as the nearest reachable point: a box-constrained Levenberg-Marquardt search from the arcs'
nearest joints and from the nearest points of a coarse grid.

What this cannot find: a solution of the refined model with none of the arcs' near it (only
where the two models' workspaces differ, at a fold): there the goal is reached from the arcs'
nearest point, on one branch.
"""

import math
import weakref

from crossstrip_ros.kinematics.inverse import IKSolution, nearest_first, REACHED_TOLERANCE, \
    unreachable
from crossstrip_ros.kinematics.sections import central_differences
import numpy as np

_ITERATIONS = 40
_MAX_STEP = 2e-3          # m: a Newton step is cut to this (the models differ by less)
_BACKTRACKS = 12
# The coarse grid of joints whose tips give further starts: near a fold of the tip map (the
# straight robot) a refined model may have a solution that none of the arcs' is near.
_GRID = (33, 31)          # q1 and q2 values (tips at most ~4 mm apart)
_GRID_STARTS = 4          # the nearest local minima of the distance to the goal on it
_GRID_REACH = 6e-3        # m: a grid point farther than this from the goal starts nothing
_grids = weakref.WeakKeyDictionary()    # model -> {(lows, highs): (q1, q2, tips)}
_DAMPING = 1e-6           # (m/m)^2, relative to |J|^2: the search's Levenberg-Marquardt start


def _error(model, q, goal):
    return model._refined_tip(*q) - goal


def _jacobian(model, q):
    return central_differences(model._refined_tip, q[0], q[1])


def _newton(model, q, goal, lows, highs):
    """Return (joints, distance) after Newton's method from ``q`` within the box."""
    q = np.clip(np.asarray(q, dtype=float), lows, highs)
    error = _error(model, q, goal)
    distance = float(np.hypot(*error))
    for _ in range(_ITERATIONS):
        if distance <= 0.01 * REACHED_TOLERANCE:
            break
        step = np.linalg.lstsq(_jacobian(model, q), -error, rcond=None)[0]
        largest = np.abs(step).max()
        if largest > _MAX_STEP:
            step *= _MAX_STEP / largest
        for _ in range(_BACKTRACKS):
            trial = np.clip(q + step, lows, highs)
            trial_error = _error(model, trial, goal)
            trial_distance = float(np.hypot(*trial_error))
            if trial_distance < distance:
                break
            step *= 0.5
        else:
            break                         # no step gets closer: a boundary or a fold
        q, error, distance = trial, trial_error, trial_distance
    return q, distance


def _nearest(model, q, goal, lows, highs):
    """Return (joints, distance): a local nearest point from ``q`` (projected LM)."""
    q = np.clip(np.asarray(q, dtype=float), lows, highs)
    error = _error(model, q, goal)
    cost = float(error @ error)
    damping = None
    for _ in range(4 * _ITERATIONS):
        jacobian = _jacobian(model, q)
        normal = jacobian.T @ jacobian
        if damping is None:
            damping = _DAMPING * float(np.trace(normal))
        gradient = jacobian.T @ error
        trial = np.clip(q - np.linalg.solve(normal + damping * np.eye(2), gradient),
                        lows, highs)
        trial_error = _error(model, trial, goal)
        trial_cost = float(trial_error @ trial_error)
        if trial_cost < cost:
            converged = cost - trial_cost <= 1e-12 * cost + 1e-30
            q, error, cost, damping = trial, trial_error, trial_cost, damping * 0.3
            if converged:
                break
        else:
            damping *= 10.0
            if damping > 1e12 * float(np.trace(normal) + 1e-30):
                break
    return q, math.sqrt(cost)


def _grid(model, lows, highs):
    key = (tuple(lows), tuple(highs))
    grids = _grids.setdefault(model, {})
    if key not in grids:
        q1, q2 = np.meshgrid(np.linspace(lows[0], highs[0], _GRID[0]),
                             np.linspace(lows[1], highs[1], _GRID[1]), indexing='ij')
        grids[key] = (q1, q2, model._refined_tip(q1, q2))
    return grids[key]


def _grid_starts(model, goal, lows, highs, reach=_GRID_REACH):
    """Return the joints of the grid's local minima of the distance to ``goal``, nearest first."""
    q1, q2, tips = _grid(model, lows, highs)
    distance = np.hypot(tips[..., 0] - goal[0], tips[..., 1] - goal[1])
    padded = np.pad(distance, 1, constant_values=np.inf)
    rows, cols = distance.shape
    minimum = np.ones(distance.shape, dtype=bool)
    for di in (-1, 0, 1):
        for dj in (-1, 0, 1):
            if di or dj:
                minimum &= distance <= padded[1 + di:1 + di + rows, 1 + dj:1 + dj + cols]
    index = np.flatnonzero(minimum & (distance <= reach))
    index = index[np.argsort(distance.ravel()[index])][:_GRID_STARTS]
    return [(float(q1.ravel()[i]), float(q2.ravel()[i])) for i in index]


def refine(model, arcs_solution, goal, q1_limits, q2_limits, current):
    """Return the refined model's IKSolution from the equal arcs' (see the module)."""
    goal = np.array(goal, dtype=float)
    lows = np.array([q1_limits[0], q2_limits[0]], dtype=float)
    highs = np.array([q1_limits[1], q2_limits[1]], dtype=float)
    # Strictly inside: a friction bias is undefined with a section of no length.
    span = float(model.centreline_length(np.clip(current[0], *q1_limits)))
    lows[1] = max(lows[1], model.q2_offset + 1e-6 * span)
    starts = list(arcs_solution.solutions) or [(arcs_solution.q1, arcs_solution.q2)]
    # The current joints too: a solution next to them is the one wanted, found even where
    # the tip map folds (near the straight robot) and no other start is near it. The grid's
    # starts only where the arcs have fewer than two solutions (the most a goal has within
    # the limits): a fold may hide the refined model's second.
    starts.append(tuple(np.clip(current, lows, highs)))
    if len(arcs_solution.solutions) < 2:
        starts += _grid_starts(model, goal, lows, highs)
    found = []
    for start in starts:
        q, distance = _newton(model, start, goal, lows, highs)
        if distance <= REACHED_TOLERANCE:
            found.append((float(q[0]), float(q[1]), distance))
    if not found:
        candidates = [_nearest(model, start, goal, lows, highs) for start in
                      starts + _grid_starts(model, goal, lows, highs, reach=math.inf)]
        q, distance = min(candidates, key=lambda candidate: candidate[1])
        if distance <= REACHED_TOLERANCE:
            found.append((float(q[0]), float(q[1]), distance))
        else:
            nearest = tuple(float(v) for v in model._refined_tip(*q))
            return unreachable(goal, q, nearest, distance, q1_limits, q2_limits)
    # Newton's ends of one solution agree to about 1e-12 m; 1e-8 m keeps folds' pairs apart.
    return nearest_first(found, current, tolerance=1e-8)


def near(model, goal, q_near, q1_limits, q2_limits):
    """
    Return the solution that Newton's method reaches from ``q_near``, or None.

    Following a path in small steps, this is the next point of the branch followed: one
    Newton solve instead of the full search.
    """
    lows = np.array([q1_limits[0], q2_limits[0]], dtype=float)
    highs = np.array([q1_limits[1], q2_limits[1]], dtype=float)
    q, distance = _newton(model, q_near, np.array(goal, dtype=float), lows, highs)
    if distance > REACHED_TOLERANCE:
        return None
    return IKSolution(q1=float(q[0]), q2=float(q[1]), reachable=True, tip_error=float(distance),
                      solutions=((float(q[0]), float(q[1])),))
