"""
Calibration on plants of different structure (issue 24), without ROS.

For each plant of ``crossstrip_testing.calibration_lab.PLANTS``: poses taken as goals are
executed (the goal executor in open loop on the plant: IK goal, straight path, dither; the
paper's 35 configurations and 40 random ones, 30 tracker frames each), the parameter set
chosen by 5-fold held-out error, and the true open-loop in-plane error of 30 random reachable
goals with the nominal model, the paper's five fitted, and the chosen set. Also the cost of
the refined model (FK, Jacobian, IK) against the paper's closed form, in the same run.

Run: python bench/bench_calibration.py [--quick]
"""

import argparse
import timeit

import _source_tree  # noqa: F401 - the package and test/ on sys.path
from crossstrip_ros.kinematics import CrossStripModel
from crossstrip_ros.measured.calibration import calibrate, PAPER_FIT, select
from crossstrip_testing.calibration_lab import evaluation_goals, NOMINAL, open_loop_error, \
    PLANTS, take_poses
from crossstrip_testing.verdicts import add_quick_option, report, Table, verdict
import numpy as np

REFINED = CrossStripModel(0.078, 0.0046, 0.35, 0.0002, -0.0008, 0.04, friction_bias=3.5e-5,
                          contact_loss=0.4)


def label(fit):
    extra = [name for name in fit if name not in PAPER_FIT]
    return "paper's five" + (' + ' + ' + '.join(extra) if extra else '')


# Per call, refined: a servo command at 100 Hz computes one Jacobian; a tip goal solves one
# IK (a tenth of a 1 s move at most; a straight move's samples are Newton steps from the
# previous one, not full solves).
TARGETS = {'tip': 1e-3, 'tip_jacobian': 2e-3, 'inverse (per goal)': 100e-3}


def model_cost():
    """Yield (what, closed form s, refined s) per call."""
    closed = CrossStripModel(0.078, 0.0046, 0.35, 0.0002, -0.0008, 0.04)
    rng = np.random.default_rng(3)
    goals = [tuple(closed.tip(rng.uniform(-0.0035, 0.0035), rng.uniform(0.022, 0.048)))
             for _ in range(40)]
    for what, call, number in (
            ('tip', lambda m: m.tip(0.002, 0.03), 2000),
            ('tip_jacobian', lambda m: m.tip_jacobian(0.002, 0.03), 2000),
            ('inverse (per goal)', lambda m: [m.inverse(*g) for g in goals], 3)):
        per = len(goals) if what.startswith('inverse') else 1
        yield what, *(timeit.timeit(lambda: call(m), number=number) / number / per
                      for m in (closed, REFINED))


def main():
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    add_quick_option(parser)
    args = parser.parse_args()
    cost = Table('call', 'model', 'time', 'refined / closed form', 'target')
    for what, closed, refined in model_cost():
        cost.add(what, "paper's arcs (closed form)", f'{closed * 1e6:.0f} us', '1', '(baseline)')
        cost.add(what, 'refined sections', f'{refined * 1e6:.0f} us', f'{refined / closed:.1f}x',
                 f'<= {TARGETS[what] * 1e3:g} ms: {verdict(refined <= TARGETS[what])}')
    cost.show()
    print()
    plants = ['testbed'] if args.quick else sorted(PLANTS)
    table = Table('plant', 'nominal', "paper's five", 'chosen set', 'chosen: open loop',
                  'held-out (chosen)', 'chosen / nominal',
                  'target: within 1.0 mm and 0.4x nominal')
    held = Table('plant', 'parameter set', 'held-out in-plane error (5-fold)', 'target')
    worst = 0.0
    for name in plants:
        plant = PLANTS[name]
        data = take_poses(plant)
        selection = select(data)
        paper = calibrate(data, fit=PAPER_FIT).model()
        chosen = selection.calibration.model()
        goals = evaluation_goals(plant, (NOMINAL, paper, chosen))
        nominal, five, after = (open_loop_error(plant, m, goals) for m in (NOMINAL, paper, chosen))
        worst = max(worst, after)
        table.add(name, f'{nominal * 1e3:.2f} mm', f'{five * 1e3:.2f} mm', label(selection.fit),
                  f'{after * 1e3:.2f} mm',
                  f'{dict(selection.held_out)[selection.fit] * 1e3:.2f} mm',
                  f'{after / nominal:.2f}', verdict(after <= 1e-3 and after <= 0.4 * nominal))
        for fit, error in selection.held_out:
            held.add(name, label(fit), f'{error * 1e3:.3f} mm', '(no target)')
        for warning in selection.calibration.warnings:
            print(f'  {name}: warning: {warning}')
    report(f'calibrated open loop: worst plant {worst * 1e3:.2f} mm', '1.0 mm', worst <= 1e-3)
    table.show()
    print()
    held.show()


if __name__ == '__main__':
    main()
