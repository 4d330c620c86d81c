"""
``ros2 run crossstrip_ros model_report data.csv`` and ``ros2 run crossstrip_ros plot_workspace``.

Command-line tools; they start no ROS node.
"""

import argparse
import sys

from crossstrip_ros.kinematics import CrossStripModel
from crossstrip_ros.measured.calibration import calibrate, format_calibration, \
    format_selection, select, write_yaml
from crossstrip_ros.measured.data import load_csv, MeasurementError
from crossstrip_ros.measured.report import evaluate, format_report, summarize


def report_parser():
    parser = argparse.ArgumentParser(
        prog='model_report',
        description='Compare measured shapes (CSV with columns q1,q2,s,x,y,z in metres, one row '
                    'per measured point) with the model: tip error per pose, mean and worst '
                    '(mm and % of L), mean tip error and largest out-of-plane distance per q2 '
                    "(the paper's Figs. 7-9, as PNGs when matplotlib is installed); with "
                    '--calibrate, fit d, the q1 and q2 offsets, the base rotation and the '
                    "length change (and the friction's bias and the curvature lost at the "
                    'disc where poses held out of the fit say they help), and write a '
                    'parameter YAML the nodes load.')
    parser.add_argument('data', help='measurement CSV')
    parser.add_argument('--length', type=float, default=0.078, help='L in metres (0.078)')
    parser.add_argument('--sheath-inner-diameter', type=float, default=0.004,
                        help='d in metres (0.004)')
    parser.add_argument('--calibrate', action='store_true', help='fit the model parameters')
    parser.add_argument('--yaml', default='calibration.yaml',
                        help='where --calibrate writes the parameters (calibration.yaml)')
    add_folds_option(parser)
    parser.add_argument('--figures', default='model_report',
                        help="directory for the PNGs ('' for none; default model_report)")
    return parser


def report_main(argv=None):
    """Run model_report; return the exit status."""
    args = report_parser().parse_args(argv)
    try:
        model = CrossStripModel(args.length, args.sheath_inner_diameter)
        data = load_csv(args.data)
        errors = evaluate(model, data)
    except (MeasurementError, ValueError) as error:
        print(f'model_report: error: {error}', file=sys.stderr)
        return 2
    summary = summarize(errors, model.length)
    print(format_report(errors, summary, model.length, "Model error (the paper's model)"))
    figure_sets = [(model, errors, summary, 'report')]
    if args.calibrate:
        try:
            fitted_set = calibrate_and_report(data, model, args.yaml, args.folds)
        except ImportError as error:
            print(f'model_report: error: {error}', file=sys.stderr)
            return 2
        figure_sets.append(fitted_set)
    write_figures(data, figure_sets, args.figures)
    return 0


def add_folds_option(parser):
    """Add --folds: how the parameter set is chosen by held-out error."""
    parser.add_argument('--folds', type=int, default=5,
                        help='k of the k-fold held-out errors that choose the parameter set '
                             "(default 5; 0 fits the paper's five without choosing; needs at "
                             'least 2k poses)')


def calibrate_and_report(data, model, yaml_path, folds=5):
    """
    Fit the model to the data, print the fit and the calibrated error, write the YAML.

    With ``folds`` and enough poses (2 ``folds``), the parameter set is the one whose fits
    predict held-out poses best (:func:`~crossstrip_ros.measured.calibration.select`), and
    the held-out errors are printed; otherwise the paper's five are fitted. Returns the
    calibrated figure set (model, errors, summary, 'calibrated').
    """
    if folds and len(data.poses()) >= 2 * folds:
        selection = select(data, folds=folds, length=model.length,
                           sheath_inner_diameter=model.sheath_inner_diameter)
        result = selection.calibration
        print(format_selection(selection))
    else:
        if folds:
            print(f'{len(data.poses())} poses: too few for {folds}-fold held-out errors; '
                  "fitting the paper's five without them")
        result = calibrate(data, model.length, model.sheath_inner_diameter)
        print(format_calibration(result))
    fitted = result.model()
    errors = evaluate(fitted, data)
    summary = summarize(errors, model.length)
    print(format_report(errors, summary, model.length, 'Model error (calibrated)'))
    print(f'parameters: {write_yaml(yaml_path, result)}')
    return fitted, errors, summary, 'calibrated'


def write_figures(data, figure_sets, directory):
    """Write Figs. 7-9 for each (model, errors, summary, prefix) to ``directory`` ('' none)."""
    if not directory:
        return
    try:
        from crossstrip_ros.measured.figures import plot_report
        for model, errors, summary, prefix in figure_sets:
            paths = plot_report(model, data, errors, summary, directory, prefix)
            print('figures: ' + ', '.join(paths))
    except ImportError:
        print('figures skipped: matplotlib is not installed')


def workspace_parser():
    parser = argparse.ArgumentParser(
        prog='plot_workspace',
        description="Draw the robot's workspace like the paper's Fig. 4 (sampled backbones and "
                    'the reachable tips) for any joint limits, to a PNG; print its extents.')
    parser.add_argument('--q1-limits', type=float, nargs=2, default=(-0.004, 0.004),
                        metavar=('LOW', 'HIGH'), help='q1 limits in metres (-0.004 0.004)')
    parser.add_argument('--q2-limits', type=float, nargs=2, default=(0.020, 0.050),
                        metavar=('LOW', 'HIGH'), help='q2 limits in metres (0.020 0.050)')
    parser.add_argument('--length', type=float, default=0.078, help='L in metres (0.078)')
    parser.add_argument('--sheath-inner-diameter', type=float, default=0.004,
                        help='d in metres (0.004)')
    parser.add_argument('--output', default='workspace.png', help='PNG path (workspace.png)')
    return parser


def workspace_main(argv=None):
    """Run plot_workspace; return the exit status."""
    args = workspace_parser().parse_args(argv)
    try:
        model = CrossStripModel(args.length, args.sheath_inner_diameter)
        _, _, tips = model.workspace(args.q1_limits, args.q2_limits, 161, 121)
    except ValueError as error:
        print(f'plot_workspace: error: {error}', file=sys.stderr)
        return 2
    print(f'tip x from {tips[..., 0].min() * 1e3:.3f} to {tips[..., 0].max() * 1e3:.3f} mm, '
          f'z from {tips[..., 1].min() * 1e3:.3f} to {tips[..., 1].max() * 1e3:.3f} mm')
    try:
        from crossstrip_ros.measured.figures import plot_workspace
        print(f'figure: {plot_workspace(model, args.q1_limits, args.q2_limits, args.output)}')
    except ImportError:
        print('figure skipped: matplotlib is not installed')
    return 0


if __name__ == '__main__':
    sys.exit(report_main())
