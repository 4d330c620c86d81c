"""
Closed-loop tip control against open loop, on the testbed's physical plant and its tracker.

- the tips of the paper's 35 configurations and 100 random reachable goals as tip goals,
  open loop (the default) and closed loop (``closed_loop: true``): the true in-plane error
  (the plant's tip, not the tracker's), goals succeeded, corrections, goal time and the ratio
  closed / open (targets: mean <= 0.3 mm, worst <= 0.5 mm, time <= 2 x open loop);
- how a correction is approached, on the executor with four plants (no ROS): from below (q -
  the dither amplitude, then q: what the node does) against straight to the corrected joints.

Random goals are tips of the physical robot at random joints inside the limits that the
model's IK also reaches.
Run: python bench/bench_closed_loop.py [--goals 100] [--quick]
(after source install/setup.bash: the interfaces)
"""

import argparse
import os

os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')

import _source_tree  # noqa: E402, F401 - the package and test/ on sys.path
from crossstrip_ros.clients.grid import configurations, PAPER_Q1, PAPER_Q2  # noqa: E402
from crossstrip_ros.demo.experiment import run_goals, testbed_client  # noqa: E402
from crossstrip_ros.kinematics import CrossStripModel  # noqa: E402
from crossstrip_ros.plant import PlantParameters  # noqa: E402
from crossstrip_ros.trajectory import closed_loop, executor  # noqa: E402
from crossstrip_testing.plant_loop import PlantLoop, reachable_goals  # noqa: E402
from crossstrip_testing.verdicts import (add_quick_option, detail, quiet_logs, Table,  # noqa: E402
                                         verdict)
import numpy as np  # noqa: E402

MODEL = CrossStripModel()
PLANTS = {'default': PlantParameters(),
          'twice the friction': PlantParameters(friction_thresholds=(3e-5, 7e-5, 1.3e-4)),
          'strip offset 5.0 mm': PlantParameters(strip_offset=0.005),
          'base turned -0.03 rad': PlantParameters(base_rotation=-0.03, q2_offset=0.0005)}


def testbed_rows(goal_sets, seed):
    rows = {}
    for loop in (False, True):
        with testbed_client({'tracker_seed': seed, 'closed_loop': loop}) as (client, testbed):
            for name, goals in goal_sets.items():
                outcomes = list(run_goals(client, testbed, goals))
                rows[name, loop] = outcomes
                true = np.array([o.true_error for o in outcomes])
                detail(f'{name}, {"closed" if loop else "open"} loop: mean '
                       f'{true.mean() * 1e3:.3f} mm, worst {true.max() * 1e3:.3f} mm')
    return rows


def straight_correction(q1, q2, amplitude, q1_limits, q2_limits):
    return [(q1, q2)]


def approach_rows(count):
    rows = []
    for variant, approach in (('from below (the node)', closed_loop.approach_from_below),
                              ('straight', straight_correction)):
        executor.approach_from_below = approach
        try:
            for name, plant in PLANTS.items():
                loop = PlantLoop(plant=plant)
                ends, errors = [], []
                for x, z in reachable_goals(count, plant, seed=7):
                    ends.append(loop.run(x, z))
                    errors.append(loop.true_error(x, z))
                rows.append((variant, name, sum(e.state == 'succeeded' for e in ends),
                             len(ends), np.mean([e.values['iterations'] for e in ends]),
                             np.mean(errors), np.max(errors)))
        finally:
            executor.approach_from_below = closed_loop.approach_from_below
    return rows


def main():
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('--goals', type=int, default=100, help='random goals (default 100)')
    add_quick_option(parser)
    args = parser.parse_args()
    if args.quick:
        args.goals = 2
    quiet_logs()
    approaches = Table('correction approached', 'plant', 'succeeded', 'corrections (mean)',
                       'true error mean', 'worst', 'target mean 0.3 mm, worst 0.5 mm')
    for variant, name, done, count, iterations, mean, worst in approach_rows(
            2 if args.quick else 30):
        # The straight approach is the baseline the node's way is measured against.
        shown = verdict(done == count and mean <= 0.3e-3 and worst <= 0.5e-3) \
            if variant.startswith('from below') else '(baseline)'
        approaches.add(variant, name, f'{done}/{count}', f'{iterations:.1f}',
                       f'{mean * 1e3:.3f} mm', f'{worst * 1e3:.3f} mm', shown)
    approaches.show()
    print(flush=True)
    paper = [tuple(float(v) for v in MODEL.tip(q1, q2))
             for q1, q2 in configurations(PAPER_Q1, PAPER_Q2)]
    goal_sets = {
        "paper's 35 configurations" if not args.quick else "3 of the paper's configurations":
            paper[:3] if args.quick else paper,
        f'{args.goals} random reachable goals': reachable_goals(args.goals, seed=2015)}
    rows = testbed_rows(goal_sets, 8)
    table = Table('goals', 'loop', 'succeeded', 'stopped at the joint limits',
                  'true in-plane error mean', 'worst', 'of the goals within reach: mean',
                  'worst', 'corrections (mean)', 'goal time (mean)', 'closed / open time')
    for name in goal_sets:
        open_time = np.mean([o.seconds for o in rows[name, False]])
        for loop in (False, True):
            outcomes = rows[name, loop]
            true = np.array([o.true_error for o in outcomes])
            seconds = np.mean([o.seconds for o in outcomes])
            done = sum(o.state == 'succeeded' for o in outcomes)
            # A goal the loop ends at the joint limits is outside what the robot reaches
            # within them (the plant's workspace is not the model's); the rest are within.
            limited = [o.reason.startswith('the correction leaves the joint limits')
                       for o in outcomes]
            within = true[~np.array(limited)] if loop else true
            shown = ' (baseline)'
            if loop:
                shown = ' ' + verdict(within.mean() <= 0.3e-3 and within.max() <= 0.5e-3
                                      and seconds <= 2.0 * open_time)
            table.add(name, 'closed' if loop else 'open', f'{done}/{len(outcomes)}',
                      sum(limited) if loop else '-', f'{true.mean() * 1e3:.3f} mm',
                      f'{true.max() * 1e3:.3f} mm', f'{within.mean() * 1e3:.3f} mm',
                      f'{within.max() * 1e3:.3f} mm',
                      f'{np.mean([o.iterations for o in outcomes]):.1f}', f'{seconds:.2f} s',
                      f'{seconds / open_time:.2f}{shown}')
    print()
    table.show()


if __name__ == '__main__':
    main()
