"""
``live_view``: the robot's topics, live, to Foxglove over its WebSocket protocol.

    live_view [--host 127.0.0.1] [--port 8765] [--topics joint_states backbone ...]
              [--ros-args -r __ns:=/robot]

In Foxglove: Open connection, Foxglove WebSocket, ``ws://127.0.0.1:8765``; then import the
layout ``share/crossstrip_ros/config/foxglove_layout.json`` (Layouts, Import from file). No ROS
install is needed where Foxglove runs. Every topic is subscribed as serialized CDR and passed
on as it came (:mod:`crossstrip_ros.visualization.foxglove_server`). It listens on loopback
unless ``--host`` says otherwise: anyone who can reach the port sees the robot's topics.
"""

import argparse
import sys
import time

from crossstrip_ros.clients.observer import add_observer_arguments, check_observer_arguments, \
    ending_on_sigterm, observe
from crossstrip_ros.clients.ros import check_ros_args, split_ros_args
from crossstrip_ros.interpreter import yield_to_the_robot
from crossstrip_ros.recording.topics import LATCHED, TOPICS

NODE_NAME = 'crossstrip_live_view'
LOOPBACK = {'127.0.0.1', 'localhost', '::1'}


def build_parser():
    """Return live_view's argument parser."""
    parser = argparse.ArgumentParser(
        prog='live_view',
        description="Serve the robot's topics to Foxglove (its WebSocket protocol, ROS 2 "
                    'schemas, CDR) until Ctrl-C or SIGTERM. ROS arguments follow --ros-args '
                    '(e.g. -r __ns:=/robot).',
        epilog='Topics (default all): ' + ', '.join(TOPICS))
    parser.add_argument('--host', default='127.0.0.1',
                        help='the address to listen on (default 127.0.0.1: this machine only)')
    parser.add_argument('--port', type=int, default=8765,
                        help="the TCP port (default 8765, Foxglove's; 0: any free one)")
    add_observer_arguments(parser, 'serve')
    return parser


class Relay:
    """The subscriptions of a node, each passing what it takes on to the live view."""

    def __init__(self, node, view, topics):
        from crossstrip_ros.nodes import qos
        from crossstrip_ros.recording.message_types import message_class

        for topic in topics:
            type_name, profile = TOPICS[topic]
            name = node.resolve_topic_name(topic)
            view.add_topic(name, type_name, latched=topic in LATCHED)
            node.create_subscription(
                message_class(type_name), topic,
                lambda data, info, name=name: view.log(name, data, info['received_timestamp']),
                getattr(qos, profile), raw=True)


def main(argv=None):
    """Serve until Ctrl-C or SIGTERM; return the exit status."""
    ours, ros_args = split_ros_args(argv)
    parser = build_parser()
    args = parser.parse_args(ours)
    check_observer_arguments(parser, 'live_view', args)
    if not 0 <= args.port <= 65535:
        parser.exit(2, f'live_view: error: --port must be 0 ... 65535, got {args.port}\n')
    check_ros_args('live_view', ros_args)
    yield_to_the_robot(args.nice)
    from crossstrip_ros.visualization.foxglove_server import LiveView, LiveViewError

    start = time.monotonic()
    with ending_on_sigterm():
        try:
            view = LiveView(args.host, args.port)
        except LiveViewError as error:
            parser.exit(2, f'live_view: error: {error}\n')
        if args.host not in LOOPBACK:
            print(f'live_view: warning: listening on {args.host}: whoever reaches port '
                  f"{view.port} sees the robot's topics", file=sys.stderr, flush=True)
        try:
            status = observe('live_view', NODE_NAME, ros_args,
                             lambda node: Relay(node, view, args.topics),
                             f'live_view: {len(args.topics)} topics on {view.url} (Foxglove: '
                             f'Open connection, Foxglove WebSocket)')
        finally:
            view.close()
    if status:
        return status
    served = sum(view.counts.values())
    print(f'live_view: {served} messages served in {time.monotonic() - start:.1f} s')
    return 0


if __name__ == '__main__':
    sys.exit(main())
