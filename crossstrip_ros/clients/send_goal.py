"""
``ros2 run crossstrip_ros send_goal X Z``: send one tip goal and follow it to its end.

Stamps the goal now (its goal id), publishes it on ``tip_goal`` once the trajectory node's
subscription is matched, prints every state of it that ``goal_status`` reports (accepted,
executing with the dither cycle, the terminal state with its values) and exits 0 only on
``succeeded``.
"""

import argparse
import sys
import time

from crossstrip_ros.clients.ros import client_node, split_ros_args

NODE_NAME = 'crossstrip_send_goal'
EXIT_FAILED, EXIT_NO_ANSWER, EXIT_ARGUMENTS = 1, 1, 2


def build_parser():
    parser = argparse.ArgumentParser(
        prog='send_goal',
        description='Send one planar tip goal (x, z in metres, frame crossstrip_base) to the '
                    'trajectory node on tip_goal, print its states from goal_status as they '
                    'come (accepted, executing with the dither cycle, then succeeded, '
                    'rejected, aborted, preempted or canceled with its values), and exit 0 on '
                    'succeeded, 1 otherwise (or when no answer comes within --timeout), 2 for '
                    'bad arguments. ROS arguments follow --ros-args (e.g. -r __ns:=/robot).',
        epilog='Topics: publishes tip_goal (geometry_msgs/PointStamped); subscribes '
               'goal_status (diagnostic_msgs/DiagnosticStatus).')
    parser.add_argument('x', type=float, help='tip x in the bending plane (m)')
    parser.add_argument('z', type=float, help='tip z along the sheath (m)')
    parser.add_argument('--y', type=float, default=0.0, help='out of the plane (m; default 0)')
    parser.add_argument('--frame', default='crossstrip_base',
                        help='frame of the goal (default crossstrip_base)')
    parser.add_argument('--timeout', type=float, default=60.0,
                        help='s to wait for the trajectory node and for the end (default 60)')
    return parser


def describe(status):
    """Return one line for a goal_status: the state, its phase and dither cycle, or values."""
    values = {kv.key: kv.value for kv in status.values}
    if status.message == 'executing':
        correction = f', correction {values["iterations"]}' \
            if values.get('phase') == 'correcting' else ''
        return (f'executing ({values.get("phase", "-")}{correction}, dither cycle '
                f'{values.get("dither_cycle", "-")})')
    if status.message == 'accepted':
        return f'accepted: goal {status.hardware_id}, joints q1 {values.get("q1")} m, q2 ' \
               f'{values.get("q2")} m'
    shown = ', '.join(f'{k} {v}' for k, v in values.items() if k != 'reason')
    reason = f': {values["reason"]}' if values.get('reason') else ''
    return f'{status.message}{reason} ({shown})'


def main(argv=None):
    """Run send_goal; return the exit status."""
    ours, ros_args = split_ros_args(argv)
    parser = build_parser()
    args = parser.parse_args(ours)
    if not args.timeout > 0.0:
        parser.exit(EXIT_ARGUMENTS, f'send_goal: error: --timeout must be > 0, got '
                                    f'{args.timeout}\n')
    from crossstrip_ros.clients.goal_client import GoalClient

    try:
        with client_node(NODE_NAME, ros_args) as node:
            client = GoalClient(node, args.frame)
            deadline = time.monotonic() + args.timeout
            # A goal published before the trajectory node has matched us would be lost.
            while client.goals.get_subscription_count() == 0:
                if time.monotonic() > deadline:
                    print(f'send_goal: no subscriber on {client.goals.topic_name} within '
                          f'{args.timeout:g} s: is crossstrip_trajectory running (same '
                          f'ROS_DOMAIN_ID, namespace)?', file=sys.stderr)
                    return EXIT_NO_ANSWER
                time.sleep(0.05)
            goal_id = client.send(args.x, args.z, args.y)
            print(f'sent goal {goal_id}: x {args.x} m, z {args.z} m', flush=True)
            end = client.wait(goal_id, max(deadline - time.monotonic(), 0.0),
                              lambda status: print(describe(status), flush=True))
            if end is None:
                print(f'send_goal: goal {goal_id} did not end within {args.timeout:g} s',
                      file=sys.stderr)
                return EXIT_NO_ANSWER
            return 0 if end.message == 'succeeded' else EXIT_FAILED
    except KeyboardInterrupt:
        return EXIT_FAILED


if __name__ == '__main__':
    sys.exit(main())
