"""
The physical plant and its tracker: their cost, the dither study, and the calibrate run.

- the plant's cost per slide update (PhysicalRobot vs the ideal model, the ratio) and the
  testbed's CPU while goals run: without a tracker, with the tracker on the ideal robot, and
  on the physical robot;
- the dither study: the paper's 35 configurations measured through the testbed with and
  without the hysteresis dither, each reached as the paper did (from the previous one) and
  from 2 mm below and above in q1 -- the mean tip error and the repeatability (how far apart
  the tips of one configuration land over the three approach histories);
- the calibrate run on the paper's grid: its time at the demo's and at the driver's default
  motion, and the calibrated open-loop in-plane error of random goals against the nominal.

Run: python bench/bench_plant.py [--no-dither-study] [--quick]
(after source install/setup.bash: the interfaces)
"""

import argparse
import contextlib
import os
import resource
import tempfile
import time
import timeit
import uuid

os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')

import _source_tree  # noqa: E402, F401 - the package and test/ on sys.path
from crossstrip_ros.clients import calibrate, in_plane_error, JointClient, spinning  # noqa: E402
from crossstrip_ros.clients.grid import configurations, PAPER_Q1, PAPER_Q2  # noqa: E402
from crossstrip_ros.demo.experiment import DEMO_PARAMETERS, run_experiment  # noqa: E402
from crossstrip_ros.kinematics import CrossStripModel  # noqa: E402
from crossstrip_ros.nodes.parameters import model_from  # noqa: E402
from crossstrip_ros.plant import IdealRobot, PhysicalRobot  # noqa: E402
from crossstrip_testing import Rig  # noqa: E402
from crossstrip_testing.verdicts import (add_quick_option, detail, quiet_logs,  # noqa: E402
                                         report, Table, verdict)
import numpy as np  # noqa: E402
import yaml  # noqa: E402

MODEL = CrossStripModel()


def plant_cost():
    for name, robot in (('ideal model', IdealRobot()), ('physical robot', PhysicalRobot())):
        q = iter(np.tile(np.linspace(-0.004, 0.004, 1000), 20))
        update = timeit.timeit(lambda: robot.update(next(q), 0.035), number=10000) / 10000
        tip = timeit.timeit(robot.tip, number=2000) / 2000
        yield name, update, tip


def testbed_cpu(seconds):
    """Return CPU s per wall s of a testbed process while joint moves run, per set-up."""
    rows = []
    for name, tracker, plant in (('no tracker', False, 'physical'),
                                 ('tracker, ideal robot', True, 'ideal'),
                                 ('tracker, physical robot', True, 'physical')):
        rig = Rig(f'cpu-{uuid.uuid4().hex[:8]}', 'system', parameters=dict(
            DEMO_PARAMETERS, plant=plant), fast_supervision=False, with_tracker=tracker)
        try:
            rig.ready(30.0)
            client = JointClient(rig.client.node)
            with spinning(rig.executor):
                start_cpu, start = _cpu(), time.monotonic()
                while time.monotonic() - start < seconds:
                    for q1 in (-0.003, 0.003):
                        client.move(q1, 0.035)
                rows.append((name, (_cpu() - start_cpu) / (time.monotonic() - start)))
        finally:
            rig.close()
    return rows


def _cpu():
    usage = resource.getrusage(resource.RUSAGE_SELF)
    return usage.ru_utime + usage.ru_stime


def dither_study(seed):
    poses = configurations(PAPER_Q1, PAPER_Q2)
    results = {}
    for dither in (True, False):
        for name, approach in (('from the previous', None), ('from below', -0.002),
                               ('from above', 0.002)):
            start = time.monotonic()
            measured = list(run_experiment(poses, {'tracker_seed': seed}, 20,
                                           (0.001, 5) if dither else None, approach, marks=()))
            tips = np.array([p.tip for p in measured])
            model = np.array([MODEL.tip(p.q1, p.q2) for p in measured])
            errors = np.sqrt((tips[:, 0] - model[:, 0]) ** 2 + tips[:, 1] ** 2
                             + (tips[:, 2] - model[:, 1]) ** 2)
            results[dither, name] = (tips, errors)
            print(f'  dither {dither}, {name}: mean {errors.mean() * 1e3:.2f} mm, worst '
                  f'{errors.max() * 1e3:.2f} mm ({time.monotonic() - start:.0f} s)',
                  flush=True)
    return results


def spread(results, dither):
    tips = np.stack([results[dither, name][0] for name in
                     ('from the previous', 'from below', 'from above')])
    pairwise = np.max(np.linalg.norm(tips[:, None] - tips[None, :], axis=-1), axis=(0, 1))
    return pairwise.mean(), pairwise.max()


def calibrate_run(parameters, seed, goals):
    with tempfile.TemporaryDirectory() as directory:
        rig = Rig(f'cal-{uuid.uuid4().hex[:8]}', 'system',
                  parameters=dict(parameters, tracker_seed=seed), fast_supervision=False)
        try:
            rig.ready(30.0)
            client = JointClient(rig.client.node)
            with spinning(rig.executor):
                start = time.monotonic()
                # Its per-pose lines and report would bury the tables: kept in the directory.
                with open(os.path.join(directory, 'calibrate.log'), 'w') as log, \
                        contextlib.redirect_stdout(log):
                    status = calibrate.main(['--out', os.path.join(directory, 'c.csv'),
                                             '--yaml', os.path.join(directory, 'c.yaml')])
                seconds = time.monotonic() - start
                with open(os.path.join(directory, 'c.yaml')) as handle:
                    fitted = model_from(yaml.safe_load(handle)['/**']['ros__parameters'])
                # Goals the calibrated model calls unreachable (near z = L) would be rejected.
                goals = [g for g in goals if fitted.inverse(*g).reachable]
                errors = {}
                for name, model in (('nominal', MODEL), ('calibrated', fitted)):
                    errors[name] = []
                    for x, z in goals:
                        solution = model.inverse(x, z)
                        client.reach(solution.q1, solution.q2)
                        errors[name].append(in_plane_error((x, z), client.measure(20)[0]))
        finally:
            rig.close()
    return status, seconds, {k: np.array(v) for k, v in errors.items()}


def main():
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('--no-dither-study', action='store_true', help='skip the dither study')
    add_quick_option(parser)
    args = parser.parse_args()
    quiet_logs()
    rows = list(plant_cost())
    ideal, physical = rows
    # The drives tick at 2 kHz: a plant update must stay a small part of that 500 us.
    report(f'physical robot: {physical[1] * 1e6:.1f} us per slide update, tip '
           f'{physical[2] * 1e6:.1f} us', 'update <= 50 us', physical[1] <= 50e-6)
    detail(f'ideal model: {ideal[1] * 1e6:.1f} us per slide update, tip {ideal[2] * 1e6:.1f} us; '
           f'physical / ideal: update x{physical[1] / ideal[1]:.1f}, tip '
           f'x{physical[2] / ideal[2]:.1f}')
    cpu = testbed_cpu(2.0 if args.quick else 20.0)
    ratio = cpu[2][1] / cpu[0][1]
    report(f'testbed CPU while joint moves run, tracker and physical robot / no tracker: '
           f'x{ratio:.2f}', '<= 1.5', ratio <= 1.5)
    for name, load in cpu:
        detail(f'{name}: {load:.2f} cores')
    if args.quick:
        return
    print()
    rng = np.random.default_rng(5)
    goals = [tuple(MODEL.tip(rng.uniform(-0.0035, 0.0035), rng.uniform(0.023, 0.047)))
             for _ in range(24)]
    table = Table('calibrate, paper grid', 'time',
                  'open-loop in-plane error of random goals: nominal', 'calibrated')
    for name, parameters in (('demo motion (0.02 m/s, 0.5 m/s^2)', DEMO_PARAMETERS),
                             ("driver's default motion (0.01 m/s, 0.1 m/s^2)", {})):
        status, seconds, errors = calibrate_run(parameters, 11, goals)
        table.add(name, f'{seconds:.0f} s (target 180 s: '
                        f'{verdict(status == 0 and seconds <= 180.0)})',
                  f'mean {errors["nominal"].mean() * 1e3:.2f} mm',
                  f'mean {errors["calibrated"].mean() * 1e3:.2f} mm, worst '
                  f'{errors["calibrated"].max() * 1e3:.2f} mm (target mean 1.0 mm: '
                  f'{verdict(errors["calibrated"].mean() <= 1e-3)})')
    table.show()
    if args.no_dither_study:
        return
    print()
    results = dither_study(2015)
    table = Table('dither', 'approach', 'mean tip error', 'worst',
                  'repeatability over the three approaches: mean', 'worst',
                  'target: the dither repeats better')
    with_dither, without = spread(results, True), spread(results, False)
    for dither in (True, False):
        mean_spread, worst_spread = spread(results, dither)
        shown = verdict(with_dither[0] < without[0]) if dither else '(baseline)'
        for name in ('from the previous', 'from below', 'from above'):
            errors = results[dither, name][1]
            table.add('+/-1 mm x 5' if dither else 'none', name, f'{errors.mean() * 1e3:.2f} mm',
                      f'{errors.max() * 1e3:.2f} mm', f'{mean_spread * 1e3:.2f} mm',
                      f'{worst_spread * 1e3:.2f} mm', shown)
    table.show()


if __name__ == '__main__':
    main()
