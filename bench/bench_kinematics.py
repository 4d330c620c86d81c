"""
Benchmarks of the kinematic model: prints figures with their targets, asserts nothing.

- forward kinematics: tip evaluations per second on a vectorised batch of 1e6;
- inverse kinematics: median and p99 time per goal, success rate and worst tip error over
  10 000 reachable goals, against a baseline solved in the same process on the same goals:
  scipy.optimize.least_squares, bounded, multi-start from 4 seeds, with our analytic Jacobian.

Run: make bench (or python bench/bench_kinematics.py [--quick],
after source install/setup.bash)
"""

import argparse
import math
import time

import _source_tree  # noqa: E402, F401 - the package and test/ on sys.path
from crossstrip_ros.kinematics import CrossStripModel, REACHED_TOLERANCE
from crossstrip_testing.verdicts import add_quick_option, detail, report
import numpy as np
from scipy.optimize import least_squares

Q1_LIMITS = (-0.004, 0.004)
Q2_LIMITS = (0.020, 0.050)


def bench_forward(model, rng, batch=1_000_000, repeats=5):
    q1 = rng.uniform(*Q1_LIMITS, batch)
    q2 = rng.uniform(*Q2_LIMITS, batch)
    best = math.inf
    for _ in range(repeats):
        start = time.perf_counter()
        model.tip(q1, q2)
        best = min(best, time.perf_counter() - start)
    return batch / best


def solve_ours(model, goals):
    times, errors, solved = [], [], 0
    for x, z in goals:
        start = time.perf_counter()
        result = model.inverse(x, z, Q1_LIMITS, Q2_LIMITS)
        times.append(time.perf_counter() - start)
        errors.append(result.tip_error)
        solved += result.reachable and result.tip_error <= REACHED_TOLERANCE
    return np.array(times), np.array(errors), solved


def solve_baseline(model, goals):
    """
    Solve as a user otherwise would: bounded least squares from up to 4 seeds.

    The seeds are tried in turn and the first that reaches the goal ends the search (else the
    best is kept); tolerances are tight enough for 1e-9 m, and the Jacobian is the analytic one.
    """
    lower, upper = (Q1_LIMITS[0], Q2_LIMITS[0]), (Q1_LIMITS[1], Q2_LIMITS[1])
    seeds = [(q1, q2) for q1 in (-0.002, 0.002) for q2 in (0.0275, 0.0425)]
    times, errors, solved = [], [], 0
    for goal in goals:
        start = time.perf_counter()
        best = math.inf
        for seed in seeds:
            fit = least_squares(lambda q: model.tip(q[0], q[1]) - goal, seed,
                                jac=lambda q: model.tip_jacobian(q[0], q[1]),
                                bounds=(lower, upper), xtol=1e-12, ftol=1e-12, gtol=1e-12)
            best = min(best, float(np.hypot(*fit.fun)))
            if best <= REACHED_TOLERANCE:
                break
        times.append(time.perf_counter() - start)
        errors.append(best)
        solved += best <= REACHED_TOLERANCE
    return np.array(times), np.array(errors), solved


def main():
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('--goals', type=int, default=10_000)
    parser.add_argument('--seed', type=int, default=2015)
    add_quick_option(parser)
    args = parser.parse_args()
    if args.quick:
        args.goals = 200
    batch, repeats = (10_000, 2) if args.quick else (1_000_000, 5)
    rng = np.random.default_rng(args.seed)
    model = CrossStripModel()

    rate = bench_forward(model, rng, batch, repeats)
    report(f'forward kinematics: {rate:.3g} tip evaluations/s (batch of {batch:.0e}, best of '
           f'{repeats})', '>= 5e6 /s', rate >= 5e6)

    q1 = rng.uniform(*Q1_LIMITS, args.goals)
    q2 = rng.uniform(*Q2_LIMITS, args.goals)
    goals = model.tip(q1, q2)
    ours_t, ours_e, ours_ok = solve_ours(model, goals)
    report(f'inverse kinematics, ours, {args.goals} reachable goals: '
           f'median {np.median(ours_t) * 1e6:.1f} us, p99 {np.percentile(ours_t, 99) * 1e6:.1f} '
           f'us per goal; success {100.0 * ours_ok / args.goals:.2f} %; '
           f'worst tip error {ours_e.max():.2e} m', 'median <= 100 us, success 100 %',
           np.median(ours_t) <= 100e-6 and ours_ok == args.goals)
    base_t, base_e, base_ok = solve_baseline(model, goals)
    detail(f'baseline (least_squares, 4 seeds), same goals: '
           f'median {np.median(base_t) * 1e6:.1f} us, p99 {np.percentile(base_t, 99) * 1e6:.1f} '
           f'us per goal; success {100.0 * base_ok / args.goals:.2f} %; '
           f'worst tip error {base_e.max():.2e} m')
    ratio = np.median(base_t) / np.median(ours_t)
    report(f'speed ratio baseline/ours: {ratio:.1f}x (median), '
           f'{base_t.sum() / ours_t.sum():.1f}x (total time)', '>= 20x', ratio >= 20.0)


if __name__ == '__main__':
    main()
