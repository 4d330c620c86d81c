"""
``ros2 run crossstrip_ros paper_experiment``: the experiment grid of Remirez & Webster (2015).

The paper measured 35 configurations, q2 in {20, 25, ..., 50} mm and q1 in {-4, -2, 0, 2, 4} mm.
This prints what the model predicts for each: the curvature, the tip (x, z) and the tip heading.
"""

import argparse
import sys

from crossstrip_ros.kinematics import CrossStripModel
import numpy as np

PAPER_Q2 = np.arange(20, 51, 5) * 1e-3
PAPER_Q1 = np.array([-4, -2, 0, 2, 4]) * 1e-3


def experiment_grid(model):
    """Return one row per paper configuration: (q2, q1, kappa, x, z, heading) in SI units."""
    q2, q1 = (a.ravel() for a in np.meshgrid(PAPER_Q2, PAPER_Q1, indexing='ij'))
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
        description="Print the model prediction for the 35 configurations of the paper's "
                    'experiment (q2 = 20..50 mm, q1 = -4..4 mm): curvature, tip (x, z) and '
                    'tip heading. Starts no ROS node.')
    parser.add_argument('--length', type=float, default=0.078,
                        help='centreline length L of the sheath in metres (default 0.078)')
    parser.add_argument('--sheath-inner-diameter', type=float, default=0.004,
                        help='inner diameter d of the sheath in metres (default 0.004)')
    return parser


def main(argv=None):
    """Run the command line tool."""
    args = build_parser().parse_args(argv)
    try:
        model = CrossStripModel(args.length, args.sheath_inner_diameter)
    except ValueError as error:
        print(f'paper_experiment: {error}', file=sys.stderr)
        return 2
    print(format_grid(model, experiment_grid(model)))
    return 0


if __name__ == '__main__':
    sys.exit(main())
