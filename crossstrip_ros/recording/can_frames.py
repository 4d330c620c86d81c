"""
The CAN frames of a session into its MCAP file, beside the topics (``record --can-log``).

The frames come from the driver's ``can_log`` (any python-can log: candump ``.log``, ``.asc``,
``.blf``, ``.csv``), read with python-can's ``can.LogReader`` once the driver has ended it.
Each is written on the channel ``/can/frames`` as a ``can_msgs/msg/Frame`` -- the type
ros2_socketcan and ros2_canopen publish frames as, so Foxglove and ``ros2 bag`` show them as
they show those -- CDR-encoded by mcap-ros2-support from the definition below, with its bus
time as log and publish time (the driver stamps with the wall clock, as ROS stamps the
topics: one time line). ``header.frame_id`` says the direction: ``tx`` for what the driver
sent, ``rx`` for what it received; ``header.stamp`` is the bus time too.
"""

from crossstrip_ros.recording.definitions import DELIMITER, message_definition

FRAME_TYPE = 'can_msgs/msg/Frame'
TOPIC = '/can/frames'
# can_msgs/msg/Frame as ros2_socketcan's can_msgs (ros-industrial) defines it; can_msgs is not
# on the package index, so its text is here.
FRAME_TEXT = """std_msgs/Header header
uint32 id
bool is_rtr
bool is_extended
bool is_error
uint8 dlc
uint8[8] data"""
QOS = ('- history: keep_last\n  depth: 1000\n  reliability: reliable\n'
       '  durability: volatile\n')


class CanLogError(OSError):
    """The CAN log cannot be read (the message names the file and why)."""


def frame_definition():
    """Return the complete ros2msg definition of can_msgs/msg/Frame (with its Header)."""
    header = message_definition('std_msgs/msg/Header')
    return f'{FRAME_TEXT}\n{DELIMITER}\nMSG: std_msgs/msg/Header\n{header}'


def _encoder():
    from mcap_ros2._dynamic import serialize_dynamic

    return serialize_dynamic(FRAME_TYPE, frame_definition())[FRAME_TYPE]


def frame_message(frame):
    """Return a python-can Message as the fields of a can_msgs/msg/Frame (a dict)."""
    nanoseconds = int(round(frame.timestamp * 1e9))
    data = list(frame.data[:8]) + [0] * (8 - min(len(frame.data), 8))
    return {'header': {'stamp': {'sec': nanoseconds // 1_000_000_000,
                                 'nanosec': nanoseconds % 1_000_000_000},
                       'frame_id': 'rx' if frame.is_rx else 'tx'},
            'id': frame.arbitration_id, 'is_rtr': bool(frame.is_remote_frame),
            'is_extended': bool(frame.is_extended_id), 'is_error': bool(frame.is_error_frame),
            'dlc': frame.dlc, 'data': data}


def add_can_log(recording, path, topic=TOPIC):
    """
    Write every frame of the CAN log ``path`` to ``recording``; return how many.

    Raises CanLogError at a log that cannot be read (or read further: a log still being
    written may end in a part of a line), saying how many frames were written before it.
    """
    import can

    encode = _encoder()
    recording.add_topic(topic, FRAME_TYPE, QOS, definition=frame_definition())
    count = 0
    try:
        for frame in can.LogReader(path):
            stamp = int(round(frame.timestamp * 1e9))
            recording.write(topic, encode(frame_message(frame)), stamp, stamp)
            count += 1
    except Exception as error:          # noqa: B902 - a log cut short fails in its parser
        # python-can's readers raise what their parsing meets (ValueError, IndexError, ...) at
        # a line cut short: a log is outside input, and what came before it is kept.
        raise CanLogError(f'can log {path}: {type(error).__name__}: {error} '
                          f'(after {count} frames)') from error
    return count
