"""MCAP recordings: rosbag2's schema encoding, read back by the mcap libraries, not by ours."""

import io

from crossstrip_ros.recording.definitions import DefinitionError, DELIMITER, field_types, \
    message_definition
from crossstrip_ros.recording.mcap_file import McapRecording
from diagnostic_msgs.msg import DiagnosticStatus, KeyValue
from mcap.reader import make_reader, NonSeekingReader
from mcap_ros2.decoder import DecoderFactory
import pytest
from rclpy.serialization import serialize_message
from sensor_msgs.msg import JointState
from visualization_msgs.msg import Marker, MarkerArray


def test_a_definition_is_the_type_then_each_type_it_uses_after_the_delimiter():
    text = message_definition('sensor_msgs/msg/JointState')
    parts = text.split(DELIMITER + '\n')
    assert 'std_msgs/Header header' in parts[0] and 'float64[] position' in parts[0]
    # rosbag2's docs/message_definition_encoding.md: "MSG: <package resource name>".
    assert [part.splitlines()[0] for part in parts[1:]] == [
        'MSG: std_msgs/msg/Header', 'MSG: builtin_interfaces/msg/Time']


def test_constants_arrays_and_bounded_strings_are_read_as_rosidl_does():
    text = 'uint8 ARROW=0\nint32 X = 5\nstring<=8 short\ngeometry_msgs/Point[] points\n' \
           'Pose pose  # same package\nfloat64[3] fixed 0.0 0.0 0.0\n'
    assert field_types(text, 'geometry_msgs') == ['geometry_msgs/msg/Point',
                                                  'geometry_msgs/msg/Pose']


def test_an_unknown_type_is_named_with_where_it_was_looked_for():
    with pytest.raises(DefinitionError, match='no sensor_msgs/msg/NoSuchType.msg under share/'):
        message_definition('sensor_msgs/msg/NoSuchType')


def _messages():
    states = JointState(name=['q1', 'q2'], position=[0.002, 0.035], velocity=[0.0, -0.001])
    states.header.stamp.sec, states.header.frame_id = 12, 'crossstrip_base'
    marker = Marker(ns='backbone', id=3, type=Marker.LINE_STRIP)
    marker.scale.x = 0.001
    status = DiagnosticStatus(level=DiagnosticStatus.OK, name='crossstrip_trajectory: goals',
                              message='succeeded', hardware_id='12.000000000',
                              values=[KeyValue(key='joint_states_gap', value='0.0101')])
    from crossstrip_interfaces.action import MoveTip
    feedback = MoveTip.Impl.FeedbackMessage()
    feedback.goal_id.uuid = list(range(16))
    feedback.feedback.phase, feedback.feedback.dither_cycle = 'dithering', 3
    feedback.feedback.tip.x, feedback.feedback.distance = 0.012, 0.0004
    return [('/joint_states', 'sensor_msgs/msg/JointState', states),
            ('/move_tip/_action/feedback', 'crossstrip_interfaces/action/MoveTip_FeedbackMessage',
             feedback),
            ('/backbone_markers', 'visualization_msgs/msg/MarkerArray',
             MarkerArray(markers=[marker])),
            ('/goal_status', 'diagnostic_msgs/msg/DiagnosticStatus', status)]


def test_a_recording_reads_back_with_mcaps_reader_and_ros2_decoder(tmp_path):
    path = tmp_path / 'session.mcap'
    with McapRecording(str(path)) as recording:
        for number, (topic, type_name, msg) in enumerate(_messages()):
            recording.add_topic(topic, type_name, '- depth: 10\n')
            recording.write(topic, serialize_message(msg), log_time=1000 + number,
                            publish_time=900 + number)
    with open(path, 'rb') as stream:
        reader = make_reader(stream, decoder_factories=[DecoderFactory()])
        header = reader.get_header()
        summary = reader.get_summary()
        decoded = {channel.topic: (schema, channel, message, ros)
                   for schema, channel, message, ros in reader.iter_decoded_messages(
                       topics=[topic for topic, _, _ in _messages()
                               if topic != '/move_tip/_action/feedback'])}
        raw = {channel.topic: (schema, message) for schema, channel, message
               in reader.iter_messages(topics=['/move_tip/_action/feedback'])}
    assert header.profile == 'ros2'
    assert summary.statistics.message_count == 4
    schema, channel, message, states = decoded['/joint_states']
    assert (schema.name, schema.encoding, channel.message_encoding) == \
        ('sensor_msgs/msg/JointState', 'ros2msg', 'cdr')
    assert channel.metadata == {'offered_qos_profiles': '- depth: 10\n'}
    assert (message.log_time, message.publish_time) == (1000, 900)     # the first written
    assert list(states.name) == ['q1', 'q2'] and list(states.position) == [0.002, 0.035]
    assert (states.header.stamp.sec, states.header.frame_id) == (12, 'crossstrip_base')
    markers = decoded['/backbone_markers'][3].markers
    assert (markers[0].ns, markers[0].id, markers[0].type, markers[0].scale.x) == \
        ('backbone', 3, Marker.LINE_STRIP, 0.001)
    # The action's feedback: its generated type's name (MoveTip_FeedbackMessage, what
    # `ros2 bag play` needs) is one mcap_ros2's parser refuses (rosidl names have no '_'), so
    # it is read as rclpy reads it, and its definition says what the generated type holds.
    schema, message = raw['/move_tip/_action/feedback']
    assert schema.name == 'crossstrip_interfaces/action/MoveTip_FeedbackMessage'
    assert schema.data.decode().startswith(
        'unique_identifier_msgs/UUID goal_id\nMoveTip_Feedback feedback\n')
    from crossstrip_interfaces.action import MoveTip
    from rclpy.serialization import deserialize_message
    feedback = deserialize_message(message.data, MoveTip.Impl.FeedbackMessage)
    assert list(feedback.goal_id.uuid) == list(range(16))
    assert (feedback.feedback.phase, feedback.feedback.dither_cycle, feedback.feedback.tip.x,
            feedback.feedback.distance) == ('dithering', 3, 0.012, 0.0004)
    status = decoded['/goal_status'][3]
    assert (status.message, status.values[0].key, status.values[0].value) == \
        ('succeeded', 'joint_states_gap', '0.0101')


def test_a_recording_cut_short_keeps_every_chunk_before_the_cut(tmp_path):
    # As a recorder killed mid-session leaves it: no summary, no footer, a chunk half written.
    path = tmp_path / 'cut.mcap'
    recording = McapRecording(str(path), chunk_size=4096)
    recording.add_topic('/joint_states', 'sensor_msgs/msg/JointState')
    data = serialize_message(_messages()[0][2])
    for number in range(2000):
        recording.write('/joint_states', data, log_time=number)
    cut = path.read_bytes()                 # what a SIGKILL now would leave on disk
    recording.close()
    assert len(cut) > 10 * 4096
    read = []
    try:
        for _, _, message in NonSeekingReader(io.BytesIO(cut)).iter_messages(
                log_time_order=False):
            read.append(message.log_time)
    except Exception:                       # noqa: B902 - the torn end: whatever mcap raises
        pass
    # Every chunk written out before the cut: all but the one still open (well under 4 kB of
    # messages of ~90 bytes), in order.
    assert read == list(range(len(read))) and len(read) >= 2000 - 4096 // len(data) - 1
