"""
``ros2 run crossstrip_ros teleop``: drive the tip by hand, or stream one twist for a while.

Publishes ``tip_twist`` (geometry_msgs/TwistStamped, frame crossstrip_base) at ``--rate`` and
prints the servo's states from ``diagnostics`` as they change. With ``--vx``/``--vz`` it
streams that tip velocity for ``--seconds`` and stops (the trajectory node brakes the slides to
a hold after its servo_timeout); with ``--keys`` the keys set the velocity, which holds until
the next key: a/d along -x/+x, w/s along +z/-z, space stops (a zero twist holds the tip), q or
Ctrl-C quits. Exit 0 when the servo moved the tip and refused nothing, 1 otherwise, 2 for bad
arguments.
"""

import argparse
from contextlib import contextmanager
import math
import os
import select
import sys
import time

from crossstrip_ros.clients.ros import check_ros_args, client_node, split_ros_args

NODE_NAME = 'crossstrip_teleop'
EXIT_FAILED, EXIT_ARGUMENTS = 1, 2
# The servo's status (diagnostic_names): 'left/crossstrip_trajectory: servo' in /left.
SERVO_STATUS = 'crossstrip_trajectory: servo'
DISCOVERY_WAIT = 10.0      # s for the trajectory node to subscribe tip_twist
STOP_WAIT = 3.0            # s for the servo to say the stream's stop
KEYS = {'a': (-1.0, 0.0), 'd': (1.0, 0.0), 'w': (0.0, 1.0), 's': (0.0, -1.0),
        ' ': (0.0, 0.0)}


def build_parser():
    parser = argparse.ArgumentParser(
        prog='teleop',
        description='Drive the tip through tip_twist (resolved-rate teleoperation): stream '
                    'one tip velocity for --seconds (--vx, --vz in m/s), or set it with keys '
                    '(--keys: a/d -x/+x, w/s +z/-z at --speed, space stops, q quits). Prints '
                    "the servo's states from diagnostics. Exit 0 when the servo moved the "
                    'tip and refused nothing, 1 otherwise, 2 for bad arguments. ROS arguments '
                    'follow --ros-args.',
        epilog='Interfaces: publishes tip_twist (geometry_msgs/TwistStamped); subscribes '
               "diagnostics (diagnostic_msgs/DiagnosticArray) for the servo's states.")
    parser.add_argument('--vx', type=float, default=0.0, help='tip velocity along x (m/s)')
    parser.add_argument('--vz', type=float, default=0.0, help='tip velocity along z (m/s)')
    parser.add_argument('--seconds', type=float, default=1.0,
                        help='how long to stream --vx, --vz (s; default 1)')
    parser.add_argument('--keys', action='store_true',
                        help='set the velocity with keys instead (from the terminal or stdin)')
    parser.add_argument('--speed', type=float, default=0.002,
                        help='the tip speed a key sets (m/s; default 0.002)')
    parser.add_argument('--rate', type=float, default=100.0,
                        help='commands per second (default 100)')
    parser.add_argument('--frame', default='crossstrip_base',
                        help='frame of the twist (default crossstrip_base)')
    return parser


def check(args):
    """Return what is wrong with the arguments ('' if nothing)."""
    for name in ('vx', 'vz', 'seconds', 'speed', 'rate'):
        if not math.isfinite(getattr(args, name)):
            return f'--{name} must be a finite number'
    if args.rate <= 0.0 or args.rate > 1000.0:
        return f'--rate must be in (0, 1000] commands per second, got {args.rate}'
    if args.seconds < 0.0 or args.speed < 0.0:
        return '--seconds and --speed must not be negative'
    return ''


@contextmanager
def keyboard():
    """Read the terminal a key at a time (no Enter) while inside; stdin as it is otherwise."""
    if not sys.stdin.isatty():
        yield
        return
    import termios
    import tty
    saved = termios.tcgetattr(sys.stdin)
    try:
        tty.setcbreak(sys.stdin.fileno())
        yield
    finally:
        termios.tcsetattr(sys.stdin, termios.TCSADRAIN, saved)


def read_keys():
    """Return the characters waiting on stdin ('' if none; None at its end)."""
    if not select.select([sys.stdin], [], [], 0.0)[0]:
        return ''
    text = os.read(sys.stdin.fileno(), 64).decode(errors='replace')
    return text if text else None


class Teleop:
    """The stream: a publisher, the servo's states as they come, the velocity now."""

    def __init__(self, node, frame):
        from diagnostic_msgs.msg import DiagnosticArray
        from geometry_msgs.msg import TwistStamped

        from crossstrip_ros.nodes import qos

        self.node, self.frame = node, frame
        self.twists = node.create_publisher(TwistStamped, 'tip_twist', qos.COMMANDS)
        self.states = []
        node.create_subscription(DiagnosticArray, 'diagnostics', self._on_diagnostics,
                                 qos.DIAGNOSTICS)

    def _on_diagnostics(self, msg):
        for status in msg.status:
            if status.name == SERVO_STATUS or status.name.endswith('/' + SERVO_STATUS):
                self.states.append(status.message)
                print(f'servo {status.message}', flush=True)

    def send(self, vx, vz):
        from geometry_msgs.msg import TwistStamped

        msg = TwistStamped()
        msg.header.stamp = self.node.get_clock().now().to_msg()
        msg.header.frame_id = self.frame
        msg.twist.linear.x, msg.twist.linear.z = float(vx), float(vz)
        self.twists.publish(msg)

    def connected(self):
        return self.twists.get_subscription_count() > 0


def stream(teleop, args):
    """Stream --vx, --vz for --seconds, or what the keys set until q; return when done."""
    period = 1.0 / args.rate
    velocity = (args.vx, args.vz)
    end = time.monotonic() + args.seconds
    if args.keys:
        print('keys: a/d -x/+x, w/s +z/-z, space stops, q quits', flush=True)
        velocity = (0.0, 0.0)
    with keyboard():
        while args.keys or time.monotonic() < end:
            if args.keys:
                keys = read_keys()
                if keys is None or 'q' in keys:
                    break
                for key in keys:
                    if key in KEYS:
                        velocity = tuple(args.speed * v for v in KEYS[key])
                        print(f'tip velocity x {velocity[0]:g}, z {velocity[1]:g} m/s',
                              flush=True)
            teleop.send(*velocity)
            time.sleep(period)


def main(argv=None):
    """Entry point of ``ros2 run crossstrip_ros teleop``."""
    ours, ros_args = split_ros_args(argv)
    args = build_parser().parse_args(ours)
    check_ros_args('teleop', ros_args)
    wrong = check(args)
    if wrong:
        print(f'teleop: {wrong}', file=sys.stderr)
        return EXIT_ARGUMENTS
    with client_node(NODE_NAME, ros_args) as node:
        teleop = Teleop(node, args.frame)
        deadline = time.monotonic() + DISCOVERY_WAIT
        while not teleop.connected():
            if time.monotonic() > deadline:
                print(f'teleop: nothing subscribes tip_twist within {DISCOVERY_WAIT:g} s: is '
                      'the trajectory node running?', file=sys.stderr)
                return EXIT_FAILED
            time.sleep(0.05)
        try:
            stream(teleop, args)
        except KeyboardInterrupt:
            pass
        # The stop after servo_timeout, said on diagnostics (later on a busy machine).
        deadline = time.monotonic() + STOP_WAIT
        while time.monotonic() < deadline and not any(
                s.startswith(('stopped by timeout', 'idle')) for s in teleop.states[-1:]):
            time.sleep(0.02)
    moved = any(s.split(':')[0] in ('active', 'limited', 'near singular')
                for s in teleop.states)
    refused = any(': refused: ' in s or ': ignored: ' in s for s in teleop.states)
    return 0 if moved and not refused else EXIT_FAILED


if __name__ == '__main__':
    sys.exit(main())
