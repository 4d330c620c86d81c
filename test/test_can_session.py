"""The driver's CAN traffic inside a session's MCAP file, read back by the mcap libraries."""

import struct

import can
from crossstrip_ros.recording.can_frames import add_can_log, CanLogError, TOPIC
from crossstrip_ros.recording.mcap_file import McapRecording
from crossstrip_testing import set_points
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
import pytest


def read_frames(path):
    """Return the channel and the decoded can_msgs/msg/Frame messages of /can/frames."""
    with open(path, 'rb') as stream:
        reader = make_reader(stream, decoder_factories=[DecoderFactory()])
        summary = reader.get_summary()
        frames = [(message, decoded) for _, _, message, decoded
                  in reader.iter_decoded_messages(topics=[TOPIC])]
    channel = next(c for c in summary.channels.values() if c.topic == TOPIC)
    return channel, summary.schemas[channel.schema_id], frames


def test_a_moves_frames_are_in_the_session_as_the_bus_carried_them(rig, tmp_path):
    log = tmp_path / 'bus.log'
    bench = rig('driver', parameters={'can_log': str(log)}).ready()
    bench.client.send_joints(['q1'], [-0.002])
    states = bench.client.joint_states
    assert bench.until(lambda: states and abs(states[-1].position[0] + 0.002) < 1e-9)
    bench.close()                           # the driver's shutdown ends the log
    session = tmp_path / 'session.mcap'
    with McapRecording(str(session)) as recording:
        count = add_can_log(recording, str(log))
    logged = list(can.LogReader(str(log)))
    assert count == len(logged) > 100
    channel, schema, frames = read_frames(session)
    assert (channel.message_encoding, schema.name, schema.encoding) == \
        ('cdr', 'can_msgs/msg/Frame', 'ros2msg')
    assert schema.data.decode().startswith('std_msgs/Header header\nuint32 id\n')
    assert len(frames) == len(logged)
    # Each frame as python-can read it from the driver's log: time, id, data, direction (in
    # the session by time; the log holds a sent frame after the received ones of its time).
    in_session = sorted((message.log_time, frame.id, bytes(frame.data[:frame.dlc]),
                         frame.header.frame_id) for message, frame in frames)
    in_log = sorted((round(original.timestamp * 1e9), original.arbitration_id,
                     bytes(original.data), 'rx' if original.is_rx else 'tx')
                    for original in logged)
    assert in_session == in_log
    assert all(message.log_time == frame.header.stamp.sec * 1_000_000_000
               + frame.header.stamp.nanosec for message, frame in frames)
    # The set-points in the session are the ones the rig's own bus recorder saw.
    sent = [struct.unpack('<Hi', bytes(frame.data[:6]))[1] for _, frame in frames
            if frame.id == 0x201 and frame.dlc == 6 and frame.data[0] == 0x3F]
    assert sorted(set(sent)) == set_points(bench.recorder, 1) == [-2000]
    directions = {(frame.id, frame.header.frame_id) for _, frame in frames}
    assert {(0x201, 'tx'), (0x77F, 'tx'), (0x181, 'rx'), (0x701, 'rx')} <= directions


def test_an_unreadable_log_is_refused_by_name(tmp_path):
    with McapRecording(str(tmp_path / 's.mcap')) as recording:
        with pytest.raises(CanLogError, match=r'can log .*missing.log: .* \(after 0 frames\)'):
            add_can_log(recording, str(tmp_path / 'missing.log'))
