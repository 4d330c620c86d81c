"""
``ros2 run crossstrip_ros calibrate``: calibrate the model on the running robot.

Reaches a grid of joint configurations (plus ``--random`` more) the way goals are executed: as
tip goals of the trajectory node (``--via goals``, the default: its path, dither and settling;
the pose's joints are the measured ones; each goal starts from joints that make the node's IK
end it on the grid's branch), or by joint commands to the driver with the same
dither (``--via joints``). At each it averages ``tip_measured`` over ``--samples`` frames and
writes the pose to the measurement CSV as it is measured (s = L: a tip-only tracker). Then it
fits the model as ``model_report --calibrate`` does (the parameter set chosen by the error on
poses held out of the fit) and writes the parameter YAML that the kinematics and trajectory
nodes load. A run that stops (a goal or move that fails, a tracker that stops or sends only
unusable frames) says why, keeps the CSV and exits 1.
"""

import argparse
import os
import sys

from crossstrip_ros.clients.grid import dithered_from_below, parse_grid, random_configurations
from crossstrip_ros.clients.ros import check_ros_args, client_node, split_ros_args
from crossstrip_ros.measured.calibration import PAPER_FIT
from crossstrip_ros.measured.cli import add_folds_option

NODE_NAME = 'crossstrip_calibrate'

DRIVER_STATE_WAIT = 10.0    # s, at least, for the driver's latched state
# Each pose is one tip, two coordinates: the paper's five parameters need three.
MIN_POSES = (len(PAPER_FIT) + 1) // 2


def default_csv():
    """Return $ROS_HOME/crossstrip_ros/calibration.csv (~/.ros when ROS_HOME is not set)."""
    from crossstrip_ros.driver.session import ros_home
    return os.path.join(ros_home(), 'crossstrip_ros', 'calibration.csv')


def resume(args, parser, poses):
    """Return (the poses --resume's CSV does not hold yet, how many it holds); exit 2 if bad."""
    from crossstrip_ros.clients.grid import still_to_measure
    from crossstrip_ros.measured.data import load_csv, MeasurementError

    if args.out != parser.get_default('out') and os.path.abspath(args.out) != \
            os.path.abspath(args.resume):
        raise ValueError(f'--resume {args.resume} adds to that CSV: --out {args.out} would be '
                         'another (leave --out out)')
    try:
        data = load_csv(args.resume)
    except MeasurementError as error:
        raise ValueError(f'--resume: {error}') from None
    measured = [(q1, q2) for q1, q2, _ in data.poses()]
    args.out = args.resume
    return still_to_measure(poses, measured), len(measured)


def build_parser():
    parser = argparse.ArgumentParser(
        prog='calibrate',
        description='Calibrate the model on the running robot (the testbed or the real one): '
                    'reach a grid of joint configurations (and --random more) as tip goals of '
                    'crossstrip_trajectory (in open loop: its closed_loop false) or by '
                    'joint_command with the same dither (driver crossstrip_driver ready, per '
                    'driver_state), average tip_measured (geometry_msgs/PointStamped in '
                    'crossstrip_base), write the measurement CSV pose by pose, fit '
                    'sheath_inner_diameter, length_change, q1_offset, q2_offset and '
                    'base_rotation (and friction_bias, contact_loss where poses held out of '
                    'the fit say they help), and write them as a ros__parameters YAML for '
                    'the kinematics and trajectory nodes. Exit 0 when done, 1 when the run '
                    'stopped (the CSV keeps what was measured), 2 for bad arguments. ROS '
                    'arguments follow --ros-args (e.g. -r __ns:=/robot).',
        epilog='Topics: publishes tip_goal (geometry_msgs/PointStamped; --via goals) or '
               'joint_command (sensor_msgs/JointState; --via joints); subscribes goal_status, '
               'joint_states, tip_measured, driver_state.')
    parser.add_argument('--grid', default='paper',
                        help="'paper' (the paper's 35 configurations, default) or N1xN2 (N1 "
                             'values of q1 times N2 of q2 across the joint limits)')
    parser.add_argument('--random', type=int, default=0,
                        help='random configurations inside the limits after the grid (default 0)')
    parser.add_argument('--seed', type=int, default=0,
                        help='seed of the random configurations (default 0)')
    parser.add_argument('--via', choices=('goals', 'joints'), default='goals',
                        help='reach each configuration as a tip goal of the trajectory node '
                             '(default) or by joint commands to the driver')
    add_folds_option(parser)
    parser.add_argument('--dither-amplitude', type=float, default=0.001,
                        help='the dither amplitude goals are executed with (m; default 0.001, '
                             "the trajectory node's): configurations with q1 below the lower "
                             'limit plus it are left out, since the dither cannot end them '
                             'pushing q1 in')
    parser.add_argument('--samples', type=int, default=30,
                        help='tip_measured frames averaged per pose (default 30)')
    parser.add_argument('--out', default=default_csv(),
                        help='measurement CSV (default $ROS_HOME/crossstrip_ros/calibration.csv, '
                             '~/.ros when ROS_HOME is not set: outside any source tree)')
    parser.add_argument('--yaml', default=None,
                        help='parameter YAML (default: beside --out, its name ending .yaml)')
    parser.add_argument('--resume', default='', metavar='CSV',
                        help='continue a run that stopped: the configurations CSV already holds '
                             'a pose of are not measured again, new poses are added to it, and '
                             'the fit uses them all (--out is CSV then)')
    parser.add_argument('--figures', default='',
                        help="directory for Figs. 7-9 before and after ('' none, the default)")
    parser.add_argument('--q1-limits', type=float, nargs=2, default=(-0.004, 0.004),
                        metavar=('LOW', 'HIGH'), help='q1 range of an N1xN2 grid and of the '
                        'dither (m; default -0.004 0.004)')
    parser.add_argument('--q2-limits', type=float, nargs=2, default=(0.020, 0.050),
                        metavar=('LOW', 'HIGH'), help='q2 range of an N1xN2 grid (m; default '
                        '0.020 0.050)')
    parser.add_argument('--length', type=float, default=0.078,
                        help='nominal centreline length L (m; default 0.078)')
    parser.add_argument('--sheath-inner-diameter', type=float, default=0.004,
                        help='nominal inner diameter d, the start of the fit (m; default 0.004)')
    parser.add_argument('--timeout', type=float, default=30.0,
                        help='s to wait for the driver (at least '
                             f'{DRIVER_STATE_WAIT:g}), a move, or the frames (default 30)')
    return parser


def main(argv=None):
    """Run calibrate; return the exit status."""
    ours, ros_args = split_ros_args(argv)
    parser = build_parser()
    args = parser.parse_args(ours)
    check_ros_args('calibrate', ros_args)
    from crossstrip_ros.kinematics import CrossStripModel

    try:
        poses = parse_grid(args.grid, tuple(args.q1_limits), tuple(args.q2_limits))
        if args.random < 0:
            raise ValueError(f'--random must be >= 0, got {args.random}')
        poses += random_configurations(args.random, tuple(args.q1_limits),
                                       tuple(args.q2_limits), args.seed)
        if not args.dither_amplitude >= 0.0:
            raise ValueError(f'--dither-amplitude must be >= 0, got {args.dither_amplitude}')
        kept = dithered_from_below(poses, tuple(args.q1_limits), args.dither_amplitude)
        left_out = len(poses) - len(kept)
        poses = kept
        if not poses:
            raise ValueError('no configuration lies a dither amplitude above the q1 limit')
        model = CrossStripModel(args.length, args.sheath_inner_diameter)
        if args.samples < 1:
            raise ValueError(f'--samples must be >= 1, got {args.samples}')
        if args.folds < 0:
            raise ValueError(f'--folds must be >= 0, got {args.folds}')
        if not args.timeout > 0.0:
            raise ValueError(f'--timeout must be > 0, got {args.timeout}')
        resumed, planned = 0, len(poses)
        if args.resume:
            poses, resumed = resume(args, parser, poses)
        if resumed + len(poses) < MIN_POSES:
            raise ValueError(f'{resumed + len(poses)} configurations (after the '
                             f"{left_out} left out) are too few to fit the paper's "
                             f'{len(PAPER_FIT)} parameters: at least {MIN_POSES} tips')
        if args.yaml is None:
            args.yaml = os.path.splitext(args.out)[0] + '.yaml'
        for path in (args.out, args.yaml):
            os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
    except OSError as error:
        parser.exit(2, f'calibrate: error: cannot write {error.filename}: {error.strerror}\n')
    except ValueError as error:
        parser.exit(2, f'calibrate: error: {error}\n')
    from crossstrip_ros.clients.goal_client import GoalClient
    from crossstrip_ros.clients.grid import measure_goal_poses, measure_poses
    from crossstrip_ros.clients.joints import JointClient
    from crossstrip_ros.measured.recording import measure_and_report

    def skipped(q1, q2, reason):
        print(f'  skipped q1 = {q1 * 1e3:+7.3f} mm, q2 = {q2 * 1e3:6.3f} mm: {reason}',
              flush=True)

    def retrying(q1, q2, attempt, why):
        print(f'  again (try {attempt + 1}) q1 = {q1 * 1e3:+7.3f} mm, q2 = {q2 * 1e3:6.3f} mm: '
              f'the goal ended {why}', flush=True)

    def off_grid(q1, q2, joints):
        print(f'  note: the goal for q1 = {q1 * 1e3:+7.3f} mm, q2 = {q2 * 1e3:6.3f} mm ended at '
              f'q1 = {joints[0] * 1e3:+7.3f} mm, q2 = {joints[1] * 1e3:6.3f} mm: the trajectory '
              "node's model solves that tip on another branch (kept as measured)", flush=True)

    def progress(number, pose):
        x, z = (float(v) for v in model.tip(pose.q1, pose.q2))
        print(f'[{number + resumed:2d}/{planned}] q1 = {pose.q1 * 1e3:+7.3f} mm, q2 = '
              f'{pose.q2 * 1e3:6.3f} mm: tip ({pose.tip[0] * 1e3:8.3f}, '
              f'{pose.tip[1] * 1e3:7.3f}, {pose.tip[2] * 1e3:7.3f}) mm, nominal '
              f'model ({x * 1e3:8.3f}, 0, {z * 1e3:7.3f}) ({pose.seconds:.1f} s)', flush=True)

    try:
        with client_node(NODE_NAME, ros_args) as node:
            client = JointClient(node)
            goals = GoalClient(node) if args.via == 'goals' else None
            random = f' + {args.random} random' if args.random else ''
            print(f'calibrate: {planned} configurations ({args.grid}{random}; {left_out} '
                  f'with q1 under {(args.q1_limits[0] + args.dither_amplitude) * 1e3:g} mm '
                  f'left out: the dither cannot end them pushing q1 in), reached by '
                  f'{args.via}, {args.samples} tip_measured frames each; waiting for the '
                  'driver ...', flush=True)
            if args.resume:
                print(f'calibrate: resuming {args.resume}: it holds {resumed} poses; '
                      f'{len(poses)} configurations to go', flush=True)
            try:
                # A late-joining subscriber may get the driver's latched state only at the
                # writer's next DDS heartbeat (seconds): wait for it at least that long.
                client.wait_ready(max(args.timeout, DRIVER_STATE_WAIT))
            except RuntimeError as error:
                print(f'calibrate: {error}', file=sys.stderr)
                return 1
            if goals is not None:
                if not goals.wait_listener(args.timeout):
                    print(f'calibrate: nothing subscribes tip_goal within {args.timeout:g} s: '
                          'is crossstrip_trajectory running?', file=sys.stderr)
                    return 1
                run = measure_goal_poses(
                    client, goals, poses, model, args.samples, args.timeout, on_skip=skipped,
                    on_retry=retrying, on_off_grid=off_grid,
                    limits=(tuple(args.q1_limits), tuple(args.q2_limits)))
            else:
                run = measure_poses(client, poses, args.samples, (args.dither_amplitude, 5),
                                    q1_limits=tuple(args.q1_limits), timeout=args.timeout)
            return measure_and_report(run, args.out, model, args.figures, 'calibrate',
                                      progress, f'calibrate: grid {args.grid}{random}, by '
                                      f'{args.via}, {args.samples} tip_measured frames per '
                                      'pose', yaml_path=args.yaml, folds=args.folds,
                                      append=bool(args.resume))
    except KeyboardInterrupt:
        print(f'calibrate: interrupted; the poses measured so far are in {args.out}',
              file=sys.stderr)
        return 1


if __name__ == '__main__':
    sys.exit(main())
