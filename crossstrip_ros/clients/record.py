"""
``record``: the robot's topics into an MCAP file, as ``ros2 bag record -s mcap`` writes one.

    record --out session.mcap [--topics joint_states goal_status ...] [--duration 60]
           [--can-log bus.log] [--ros-args -r __ns:=/robot]

Every topic is subscribed as serialized CDR (nothing is deserialized on the way) and written
with its receive time and its publication time (the writer's source timestamp); Ctrl-C or
SIGTERM ends the file cleanly (the last chunk, the summary and the index). Relative topic
names resolve in the node's namespace, as our nodes' do. The file format:
:mod:`crossstrip_ros.recording.mcap_file`. ``--can-log``: at the end, the driver's CAN log
into the same file (:mod:`crossstrip_ros.recording.can_frames`); the frames are those in the
log then, all of them once the driver has stopped (the testbed ends ``record`` after that).
"""

import argparse
import os
import sys
import time

from crossstrip_ros.clients.observer import add_observer_arguments, check_observer_arguments, \
    ending_on_sigterm, observe
from crossstrip_ros.clients.ros import check_ros_args, split_ros_args
from crossstrip_ros.interpreter import yield_to_the_robot
from crossstrip_ros.recording.topics import offered_qos_yaml, TOPICS

NODE_NAME = 'crossstrip_record'


def build_parser():
    """Return record's argument parser."""
    parser = argparse.ArgumentParser(
        prog='record',
        description="Record the robot's topics to an MCAP file with ROS 2 schemas (rosbag2's "
                    'format: Foxglove and ros2 bag open it) until Ctrl-C, SIGTERM or '
                    '--duration. ROS arguments follow --ros-args (e.g. -r __ns:=/robot).',
        epilog='Topics (default all): ' + ', '.join(TOPICS))
    parser.add_argument('--out', required=True, help='the MCAP file to write')
    parser.add_argument('--duration', type=float, default=0.0,
                        help='s to record, then end the file (default 0: until Ctrl-C)')
    parser.add_argument('--can-log', default='', metavar='FILE',
                        help="at the end, the frames of the driver's can_log FILE into the "
                             'recording too (/can/frames, can_msgs/msg/Frame)')
    add_observer_arguments(parser, 'record')
    return parser


class Recorder:
    """
    The subscriptions of a node, each writing what it takes to the recording.

    On rclpy's SingleThreadedExecutor (client_node's): the EventsExecutor would cost less, but
    rclpy 7.1.6's fails on raw subscriptions (SystemError: null argument to internal routine,
    measured), and a recording takes its messages serialized.
    """

    def __init__(self, node, recording, topics):
        from crossstrip_ros.nodes import qos
        from crossstrip_ros.recording.message_types import message_class

        self.recording = recording
        for topic in topics:
            type_name, profile = TOPICS[topic]
            name = node.resolve_topic_name(topic)
            recording.add_topic(name, type_name, offered_qos_yaml(getattr(qos, profile)))
            node.create_subscription(
                message_class(type_name), topic,
                lambda data, info, name=name: self._take(name, data, info),
                getattr(qos, profile), raw=True)

    def _take(self, topic, data, info):
        if not self.recording.closed:
            self.recording.write(topic, data, info['received_timestamp'],
                                 info['source_timestamp'])


def _add_can_log(recording, path):
    """Add the CAN log's frames to the recording; a log that cannot be read is said, not fatal."""
    from crossstrip_ros.recording.can_frames import add_can_log, CanLogError

    try:
        add_can_log(recording, path)
    except CanLogError as error:
        print(f'record: warning: {error}: the rest is not in the recording',
              file=sys.stderr, flush=True)


def main(argv=None):
    """Record until Ctrl-C, SIGTERM or --duration; return the exit status."""
    ours, ros_args = split_ros_args(argv)
    parser = build_parser()
    args = parser.parse_args(ours)
    check_observer_arguments(parser, 'record', args)
    if not args.duration >= 0.0:
        parser.exit(2, f'record: error: --duration must be >= 0, got {args.duration}\n')
    check_ros_args('record', ros_args)
    yield_to_the_robot(args.nice)
    from crossstrip_ros.recording.mcap_file import McapRecording

    start = time.monotonic()
    # From before the file is opened: a SIGTERM from then on ends it cleanly (the testbed's
    # companion gets one when the testbed dies, however early).
    with ending_on_sigterm():
        try:
            os.makedirs(os.path.dirname(os.path.abspath(args.out)), exist_ok=True)
            recording = McapRecording(args.out)
        except OSError as error:
            parser.exit(2, f'record: error: cannot write {args.out}: {error.strerror}\n')
        try:
            status = observe(
                'record', NODE_NAME, ros_args,
                lambda node: Recorder(node, recording, args.topics),
                f'record: {len(args.topics)} topics to {args.out}'
                + (f' for {args.duration:g} s' if args.duration else ' until Ctrl-C'),
                args.duration)
        finally:
            try:
                if args.can_log:
                    _add_can_log(recording, args.can_log)
            finally:
                recording.close()       # whatever the log held: the file is ended
    if status:
        return status
    counts = ', '.join(f'{topic} {count}' for topic, count in recording.counts.items())
    print(f'record: {args.out}: {sum(recording.counts.values())} messages in '
          f'{time.monotonic() - start:.1f} s ({counts})')
    return 0


if __name__ == '__main__':
    sys.exit(main())
