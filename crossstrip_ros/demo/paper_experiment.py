"""
``ros2 run crossstrip_ros paper_experiment``: the experiment of Remirez & Webster (2015).

The paper measured 35 configurations, q2 in {20, 25, ..., 50} mm and q1 in {-4, -2, 0, 2, 4} mm,
each reached with a +/-1 mm dither of q1 for five cycles, with an optical tracker. By default
this runs it on the testbed in this process: every configuration is commanded as joint
positions through the driver and the simulated drives to the physical robot, the simulated
tracker measures the tip and digitises the marks along the sheath, and the result is reported
as the paper does -- tip error per pose, mean and worst, Figs. 7-9 (through ``model_report``)
-- from the measurement CSV it writes. ``--model-only`` prints the model's prediction alone.
"""

import argparse
import os
import sys

from crossstrip_ros.clients.grid import configurations, PAPER_Q1, PAPER_Q2
from crossstrip_ros.kinematics import CrossStripModel
import numpy as np


def experiment_grid(model, q1_values=PAPER_Q1, q2_values=PAPER_Q2):
    """Return one row per configuration: (q2, q1, kappa, x, z, heading) in SI units."""
    q2, q1 = (a.ravel() for a in np.meshgrid(q2_values, q1_values, indexing='ij'))
    tip = model.tip(q1, q2)
    return np.column_stack((q2, q1, model.curvature(q1), tip[:, 0], tip[:, 1],
                            model.tip_heading(q1, q2)))


def format_grid(model, rows):
    """Return the grid as a text table in millimetres and degrees."""
    lines = [f'Remirez & Webster (2015) experiment grid from the model: '
             f'L = {model.length * 1e3:g} mm, d = {model.sheath_inner_diameter * 1e3:g} mm',
             f'{"q2 [mm]":>8} {"q1 [mm]":>8} {"kappa [1/m]":>12} {"tip x [mm]":>11} '
             f'{"tip z [mm]":>11} {"heading [deg]":>14}']
    for q2, q1, kappa, x, z, heading in rows:
        lines.append(f'{q2 * 1e3:8.1f} {q1 * 1e3:8.1f} {kappa:12.3f} {x * 1e3:11.3f} '
                     f'{z * 1e3:11.3f} {np.degrees(heading) + 0.0:14.2f}')
    return '\n'.join(lines)


def build_parser():
    parser = argparse.ArgumentParser(
        prog='paper_experiment',
        description="Run the paper's experiment (q2 = 20..50 mm, q1 = -4..4 mm, each reached "
                    'with the +/-1 mm dither) on the testbed in this process: joint commands '
                    'through the driver to simulated drives and the physical robot, the tip '
                    'measured by the simulated tracker; print the tip error per pose, mean '
                    "and worst, write the measurement CSV and the paper's Figs. 7-9. With "
                    "--model-only, print the model's curvature, tip (x, z) and heading for "
                    'each configuration.')
    parser.add_argument('--model-only', action='store_true',
                        help='print the model grid only (no ROS, no drives)')
    parser.add_argument('--q1', type=float, nargs='+', default=None, metavar='MM',
                        help='q1 values in mm (default -4 -2 0 2 4)')
    parser.add_argument('--q2', type=float, nargs='+', default=None, metavar='MM',
                        help='q2 values in mm (default 20 25 ... 50)')
    parser.add_argument('--plant', choices=('physical', 'ideal'), default='physical',
                        help='the robot behind the slides (default physical; ideal = the '
                             "paper's model, exact)")
    parser.add_argument('--no-dither', action='store_true',
                        help='reach each configuration without the hysteresis dither')
    parser.add_argument('--approach', type=float, default=None, metavar='MM',
                        help='first move q1 to q1 + MM (clipped to the limits): the side each '
                             'configuration is approached from (default: from the last one)')
    parser.add_argument('--closed-loop', action='store_true',
                        help="then send the same configurations' model tips as tip goals in "
                             'closed loop (closed_loop: true) and print their table too')
    parser.add_argument('--samples', type=int, default=30,
                        help='tracker frames averaged per pose (default 30, 0.5 s at 60 Hz)')
    parser.add_argument('--seed', type=int, default=-1,
                        help='tracker noise seed (default -1: a new one each run)')
    parser.add_argument('--out', default=os.path.join('log', 'paper_experiment.csv'),
                        help='measurement CSV (default log/paper_experiment.csv)')
    parser.add_argument('--figures', default=os.path.join('log', 'paper_experiment'),
                        help="directory for Figs. 7-9 ('' for none; default "
                             'log/paper_experiment)')
    parser.add_argument('--length', type=float, default=0.078,
                        help='centreline length L for --model-only, metres (default 0.078)')
    parser.add_argument('--sheath-inner-diameter', type=float, default=0.004,
                        help='inner diameter d for --model-only, metres (default 0.004)')
    return parser


def progress_line(number, total, pose, model):
    """Return the line printed as a pose is measured (mm, s)."""
    x, z = (float(v) for v in model.tip(pose.q1, pose.q2))
    error = np.sqrt((pose.tip[0] - x) ** 2 + pose.tip[1] ** 2 + (pose.tip[2] - z) ** 2)
    return (f'[{number:2d}/{total}] q2 = {pose.q2 * 1e3:4.1f} mm, q1 = {pose.q1 * 1e3:+4.1f} '
            f'mm: tip ({pose.tip[0] * 1e3:7.3f}, {pose.tip[1] * 1e3:6.3f}, '
            f'{pose.tip[2] * 1e3:6.3f}) mm, model ({x * 1e3:7.3f}, 0, {z * 1e3:6.3f}), error '
            f'{error * 1e3:5.2f} mm ({pose.seconds:.1f} s)')


def main(argv=None):
    """Run the command line tool."""
    args = build_parser().parse_args(argv)
    q1_values = PAPER_Q1 if args.q1 is None else np.array(args.q1) * 1e-3
    q2_values = PAPER_Q2 if args.q2 is None else np.array(args.q2) * 1e-3
    try:
        model = CrossStripModel(args.length, args.sheath_inner_diameter)
    except ValueError as error:
        print(f'paper_experiment: {error}', file=sys.stderr)
        return 2
    if args.model_only:
        print(format_grid(model, experiment_grid(model, q1_values, q2_values)))
        return 0
    if args.samples < 1:
        print(f'paper_experiment: --samples must be >= 1, got {args.samples}', file=sys.stderr)
        return 2
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    from crossstrip_ros.demo.experiment import run_experiment

    poses = configurations(q1_values, q2_values)
    dither = None if args.no_dither else (0.001, 5)
    print(f'Measuring {len(poses)} configurations on the testbed ({args.plant} robot, '
          f"{'no dither' if dither is None else 'dither +/-1 mm x 5'}): joint_command -> CAN "
          f'-> simulated drives -> robot -> tracker -> tip_measured ...', flush=True)
    run = run_experiment(poses, {'plant': args.plant, 'tracker_seed': args.seed},
                         args.samples, dither,
                         None if args.approach is None else args.approach * 1e-3)
    from crossstrip_ros.measured.recording import measure_and_report

    status = measure_and_report(
        run, args.out, model, args.figures, 'paper_experiment',
        lambda number, pose: print(progress_line(number, len(poses), pose, model), flush=True),
        f'paper_experiment on the testbed ({args.plant} robot), {args.samples} tracker '
        f'frames per pose')
    if args.closed_loop and status == 0:
        status = closed_loop_goals(model, poses, args)
    return status


def closed_loop_goals(model, poses, args):
    """Send the configurations' model tips as closed-loop tip goals; print their table."""
    from crossstrip_ros.demo.experiment import format_goals, run_goals, testbed_client

    goals = [tuple(float(v) for v in model.tip(q1, q2)) for q1, q2 in poses]
    print(f"\nThe same {len(goals)} configurations as tip goals in closed loop (the model's "
          f'tips; corrected from tip_measured to within 0.2 mm) ...', flush=True)
    outcomes = []
    with testbed_client({'plant': args.plant, 'tracker_seed': args.seed,
                         'closed_loop': True}) as (client, testbed):
        for number, outcome in enumerate(run_goals(client, testbed, goals), start=1):
            outcomes.append(outcome)
            print(f'[{number:2d}/{len(goals)}] goal ({outcome.goal[0] * 1e3:7.3f}, '
                  f'{outcome.goal[1] * 1e3:6.3f}) mm: {outcome.state}, true error '
                  f'{outcome.true_error * 1e3:.3f} mm after {outcome.iterations} corrections '
                  f'({outcome.seconds:.1f} s)', flush=True)
    print(format_goals(outcomes, "Closed loop (true error: the plant's tip, in the plane)"))
    return 0 if all(o.state == 'succeeded' for o in outcomes) else 1


if __name__ == '__main__':
    sys.exit(main())
