"""
``ros2 run crossstrip_ros paper_experiment``: the experiment of Remirez & Webster (2015).

The paper measured 35 configurations, q2 in {20, 25, ..., 50} mm and q1 in {-4, -2, 0, 2, 4} mm.
By default each configuration's model tip is sent as a tip goal through the whole stack (IK, CAN,
simulated drives, kinematics) in this process, with a table of the results and a figure of the
backbones per q2 like the paper's Fig. 7. ``--model-only`` prints the model's prediction alone.
"""

import argparse
import os
import sys

from crossstrip_ros.kinematics import CrossStripModel
import numpy as np

PAPER_Q2 = np.arange(20, 51, 5) * 1e-3
PAPER_Q1 = np.array([-4, -2, 0, 2, 4]) * 1e-3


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
        description="Run the paper's experiment (q2 = 20..50 mm, q1 = -4..4 mm) as tip goals "
                    'through the whole stack on simulated drives in this process, and print a '
                    'table and write a figure like Fig. 7; or, with --model-only, print the '
                    "model's curvature, tip (x, z) and heading for each configuration.")
    parser.add_argument('--model-only', action='store_true',
                        help='print the model grid only (no ROS, no drives)')
    parser.add_argument('--q1', type=float, nargs='+', default=None, metavar='MM',
                        help='q1 values in mm (default -4 -2 0 2 4)')
    parser.add_argument('--q2', type=float, nargs='+', default=None, metavar='MM',
                        help='q2 values in mm (default 20 25 ... 50)')
    parser.add_argument('--figure', default=os.path.join('log', 'paper_experiment.png'),
                        help='where to write the figure (default log/paper_experiment.png)')
    parser.add_argument('--length', type=float, default=0.078,
                        help='centreline length L for --model-only, metres (default 0.078)')
    parser.add_argument('--sheath-inner-diameter', type=float, default=0.004,
                        help='inner diameter d for --model-only, metres (default 0.004)')
    return parser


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
    rows = experiment_grid(model, q1_values, q2_values)
    if args.model_only:
        print(format_grid(model, rows))
        return 0
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    from crossstrip_ros.demo.experiment import format_results, plot_results, run_experiment
    from crossstrip_ros.trajectory.goals import GoalState
    configurations = [(float(q1), float(q2)) for q2, q1 in rows[:, :2]]
    print(f'Running {len(configurations)} tip goals through IK -> CAN -> simulated drives -> '
          f'joint_states -> kinematics ...', flush=True)
    results = run_experiment(configurations, progress=lambda line: print(line, flush=True))
    print(format_results(results))
    try:
        os.makedirs(os.path.dirname(os.path.abspath(args.figure)), exist_ok=True)
        print(f'figure: {os.path.abspath(plot_results(results, args.figure))}')
    except ImportError:
        print('figure skipped: matplotlib is not installed')
    return 0 if all(r.state == GoalState.SUCCEEDED for r in results) else 1


if __name__ == '__main__':
    sys.exit(main())
