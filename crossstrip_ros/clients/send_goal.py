"""
``ros2 run crossstrip_ros send_goal X Z``: send one tip goal and follow it to its end.

Through the ``move_tip`` action (crossstrip_interfaces/action/MoveTip): the goal is stamped now
(its goal id), its feedback printed at each change of phase or dither cycle, its result as the
last line; Ctrl-C cancels it (the slides brake to a hold). A goal the server rejects is printed
with the reason goal_status gives. ``--topic`` sends it on ``tip_goal`` instead and prints every
state goal_status reports. Exit 0 only on ``succeeded``.
"""

import argparse
import math
import sys
import time

from crossstrip_ros.clients.ros import check_ros_args, client_node, split_ros_args

NODE_NAME = 'crossstrip_send_goal'
EXIT_FAILED, EXIT_NO_ANSWER, EXIT_ARGUMENTS = 1, 1, 2
REJECTION_WAIT = 2.0       # s for a rejected goal's goal_status to follow the answer
CANCEL_ANSWER_WAIT = 1.0   # s for the answer to a cancel (none: the server is gone)
CANCEL_WAIT = 10.0         # s for a canceled goal to stop and end


def build_parser():
    parser = argparse.ArgumentParser(
        prog='send_goal',
        description='Send one planar tip goal (x, z in metres, frame crossstrip_base) to the '
                    'trajectory node through the move_tip action, print its states as they '
                    'come (accepted, executing with the phase and dither cycle, then '
                    'succeeded, rejected, aborted, preempted or canceled with its values), and '
                    'exit 0 on succeeded, 1 otherwise (or when no answer comes within '
                    '--timeout), 2 for bad arguments. Ctrl-C cancels the goal. ROS arguments '
                    'follow --ros-args (e.g. -r __ns:=/robot).',
        epilog='Interfaces: action client of move_tip (crossstrip_interfaces/action/MoveTip); '
               'subscribes goal_status (diagnostic_msgs/DiagnosticStatus) for the reason of '
               'a rejection; with --topic publishes tip_goal (geometry_msgs/PointStamped).')
    parser.add_argument('x', type=float, help='tip x in the bending plane (m)')
    parser.add_argument('z', type=float, help='tip z along the sheath (m)')
    parser.add_argument('--y', type=float, default=0.0, help='out of the plane (m; default 0)')
    parser.add_argument('--frame', default='crossstrip_base',
                        help='frame of the goal (default crossstrip_base)')
    parser.add_argument('--timeout', type=float, default=60.0,
                        help='s to wait for the trajectory node and for the end (default 60)')
    parser.add_argument('--topic', action='store_true',
                        help='send the goal on tip_goal and follow goal_status instead of the '
                             'move_tip action')
    return parser


JOINTS = ('q1', 'q2')


def shown(name, value):
    """
    Return a value as it is worth reading: joints to the micrometre, other metres to 6 digits.

    goal_status carries every float at full precision (``repr``); printed so, a joint reads
    0.029457000000000004 m. Text that is not a number is returned as it is.
    """
    try:
        number = float(value)
    except (TypeError, ValueError):
        return str(value)
    if not math.isfinite(number):
        return 'nan' if math.isnan(number) else str(number)
    if isinstance(value, int) or (isinstance(value, str) and value.lstrip('-').isdigit()):
        return str(value)
    return f'{number:.6f}' if name in JOINTS else f'{number:.6g}'


def describe(status):
    """Return one line for a goal_status: the state, its phase and dither cycle, or values."""
    values = {kv.key: kv.value for kv in status.values}
    if status.message == 'executing':
        correction = f', correction {values["iterations"]}' \
            if values.get('phase') == 'correcting' else ''
        return (f'executing ({values.get("phase", "-")}{correction}, dither cycle '
                f'{values.get("dither_cycle", "-")})')
    if status.message == 'accepted':
        return f'accepted: goal {status.hardware_id}, joints q1 ' \
               f'{shown("q1", values.get("q1"))} m, q2 {shown("q2", values.get("q2"))} m'
    listed = ', '.join(f'{k} {shown(k, v)}' for k, v in values.items() if k != 'reason')
    reason = f': {values["reason"]}' if values.get('reason') else ''
    return f'{status.message}{reason} ({listed})'


def describe_feedback(feedback):
    """Return one line for a move_tip feedback: the phase, correction and dither cycle."""
    correction = f', correction {feedback.correction}' if feedback.phase == 'correcting' else ''
    return f'executing ({feedback.phase}{correction}, dither cycle {feedback.dither_cycle})'


def describe_result(result, x, z):
    """Return the last line for a move_tip result: the state, the reason and the values."""
    listed = ', '.join([f'goal_x {shown("goal_x", x)}', f'goal_z {shown("goal_z", z)}'] + [
        f'{name} {shown(name, getattr(result, name))}'
        for name in ('q1', 'q2', 'tip_error', 'measured_error', 'out_of_plane')] + [
        f'corrections {result.corrections}'])
    reason = f': {result.reason}' if result.reason else ''
    return f'{result.state}{reason} ({listed})'


def main(argv=None):
    """Run send_goal; return the exit status."""
    ours, ros_args = split_ros_args(argv)
    parser = build_parser()
    args = parser.parse_args(ours)
    check_ros_args('send_goal', ros_args)
    if not args.timeout > 0.0:
        parser.exit(EXIT_ARGUMENTS, f'send_goal: error: --timeout must be > 0, got '
                                    f'{args.timeout}\n')
    try:
        with client_node(NODE_NAME, ros_args) as node:
            deadline = time.monotonic() + args.timeout
            return (on_topic if args.topic else through_action)(node, args, deadline)
    except KeyboardInterrupt:
        return EXIT_FAILED


def through_action(node, args, deadline):
    """Send the goal through move_tip and follow it; return the exit status."""
    from action_msgs.msg import GoalStatus
    from crossstrip_ros.clients.goal_client import GoalClient, status_values
    from crossstrip_ros.clients.move_tip_client import MoveTipClient, SERVER_GONE

    statuses = GoalClient(node, args.frame, publish=False)     # for a rejection's reason
    client = MoveTipClient(node)
    if not client.wait_for_server(args.timeout):
        print(f'send_goal: no move_tip action server within {args.timeout:g} s: is '
              f'crossstrip_trajectory running (same ROS_DOMAIN_ID, namespace)?',
              file=sys.stderr)
        return EXIT_NO_ANSWER
    target, goal_id = statuses.target(args.x, args.z, args.y)
    print(f'sent goal {goal_id}: x {args.x} m, z {args.z} m', flush=True)
    handle = client.send(target, max(deadline - time.monotonic(), 0.0))
    if handle is None:
        print(f'send_goal: no answer to goal {goal_id} within {args.timeout:g} s',
              file=sys.stderr)
        return EXIT_NO_ANSWER
    if not handle.accepted:
        # A rejected goal has no result: its reason is on goal_status (a topic of its own).
        rejected = statuses.wait(goal_id, REJECTION_WAIT)
        reason = status_values(rejected).get('reason') if rejected is not None else \
            "the reason is on goal_status and in the trajectory node's log"
        print(f'rejected: {reason}', flush=True)
        return EXIT_FAILED
    print(f'accepted: goal {goal_id}', flush=True)
    shown = []

    def show(feedback):
        line = describe_feedback(feedback)
        if not shown or shown[-1] != line:
            shown.append(line)
            print(line, flush=True)

    gone = (f'send_goal: the move_tip server went away during goal {goal_id}: is '
            'crossstrip_trajectory still running?')
    try:
        end = client.follow(handle, max(deadline - time.monotonic(), 0.0), show)
    except KeyboardInterrupt:
        print(f'send_goal: canceling goal {goal_id} (the slides brake to a hold)',
              file=sys.stderr, flush=True)
        if client.cancel(handle, CANCEL_ANSWER_WAIT) is None:
            print(f'send_goal: no answer to the cancel within {CANCEL_ANSWER_WAIT:g} s: is '
                  'crossstrip_trajectory running?', file=sys.stderr)
            return EXIT_FAILED
        end = client.follow(handle, CANCEL_WAIT, show)
        if end == SERVER_GONE:
            print(gone, file=sys.stderr)
        elif end is not None:
            print(describe_result(end[1], args.x, args.z), flush=True)
        return EXIT_FAILED
    if end == SERVER_GONE:
        print(gone, file=sys.stderr)
        return EXIT_FAILED
    if end is None:
        print(f'send_goal: goal {goal_id} did not end within {args.timeout:g} s',
              file=sys.stderr)
        return EXIT_NO_ANSWER
    status, result = end
    print(describe_result(result, args.x, args.z), flush=True)
    return 0 if status == GoalStatus.STATUS_SUCCEEDED else EXIT_FAILED


def on_topic(node, args, deadline):
    """Publish the goal on tip_goal and follow goal_status; return the exit status."""
    from crossstrip_ros.clients.goal_client import GoalClient

    client = GoalClient(node, args.frame)
    # A goal published before the trajectory node has matched us would be lost.
    if not client.wait_listener(max(deadline - time.monotonic(), 0.0)):
        print(f'send_goal: no subscriber on {client.goals.topic_name} within '
              f'{args.timeout:g} s: is crossstrip_trajectory running (same '
              f'ROS_DOMAIN_ID, namespace)?', file=sys.stderr)
        return EXIT_NO_ANSWER
    goal_id = client.send(args.x, args.z, args.y)
    print(f'sent goal {goal_id}: x {args.x} m, z {args.z} m', flush=True)
    end = client.wait(goal_id, max(deadline - time.monotonic(), 0.0),
                      lambda status: print(describe(status), flush=True))
    if end is None:
        print(f'send_goal: goal {goal_id} did not end within {args.timeout:g} s',
              file=sys.stderr)
        return EXIT_NO_ANSWER
    return 0 if end.message == 'succeeded' else EXIT_FAILED


if __name__ == '__main__':
    sys.exit(main())
