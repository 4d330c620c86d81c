"""``live_view``: the robot's topics served to Foxglove, read by a viewer of the tests' own."""

from pathlib import Path

from crossstrip_ros.clients import live_view, spinning
from crossstrip_ros.kinematics import CrossStripModel
from crossstrip_ros.recording.topics import TOPICS
from crossstrip_ros.visualization import foxglove_layout
from crossstrip_ros.visualization.foxglove_server import LiveView, LiveViewError
from crossstrip_testing.foxglove_client import SUBPROTOCOLS, view
import pytest

MODEL = CrossStripModel()
ROOT = Path(__file__).resolve().parents[1]


def _serialized(msg):
    from rclpy.serialization import serialize_message
    return serialize_message(msg)


def test_a_viewer_gets_every_topic_with_its_ros2_schema_and_decodes_the_robot_live(rig):
    import rclpy
    from diagnostic_msgs.msg import DiagnosticStatus
    from nav_msgs.msg import Path
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.serialization import deserialize_message
    from sensor_msgs.msg import JointState

    bench = rig('system').ready(30.0)
    context = rclpy.Context()
    rclpy.init(context=context)
    node = rclpy.create_node('live_view_under_test', context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    server = LiveView(port=0)
    try:
        live_view.Relay(node, server, list(TOPICS))
        wanted = ['/backbone', '/joint_states', '/driver_state']

        def enough(seen):
            got = seen['messages']
            return len(got.get('/joint_states', ())) >= 100 and '/backbone' in got \
                and '/driver_state' in got
        with spinning(executor), spinning(bench.executor):
            seen = view(server.url, wanted, 15.0, until=enough)
    finally:
        server.close()
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown(context=context)
    assert seen['subprotocol'] in SUBPROTOCOLS
    assert seen['server_info']['name'] == 'crossstrip_ros live_view'
    # Every topic, as foxglove_bridge advertises a ROS 2 one: CDR, the ros2msg definition of
    # its type -- the type's own .msg text first, then each type it uses after its MSG: line.
    channels = seen['channels']
    assert set(channels) == {'/' + topic for topic in TOPICS}
    for topic, (type_name, _) in TOPICS.items():
        channel = channels['/' + topic]
        assert (channel['encoding'], channel['schemaName'], channel['schemaEncoding']) == \
            ('cdr', type_name, 'ros2msg'), channel
    path_schema = channels['/backbone']['schema']
    assert path_schema.startswith('# An array of poses that represents a Path')
    assert '\nMSG: geometry_msgs/msg/PoseStamped\n' in path_schema
    assert '\nMSG: std_msgs/msg/Header\n' in path_schema
    # The driver's state as it says it (a latched topic, also republished while it runs).
    state = deserialize_message(seen['messages']['/driver_state'][-1][1], DiagnosticStatus)
    assert state.message == 'ready'
    # Joint states in order of receipt at the driver's 100 Hz; the backbone decodes to the one
    # the kinematics node published, its tip the model's at the joints.
    states = seen['messages']['/joint_states']
    stamps = [stamp for stamp, _ in states]
    assert stamps == sorted(stamps)
    rate = (len(stamps) - 1) / ((stamps[-1] - stamps[0]) * 1e-9)
    assert 60.0 < rate < 140.0, rate
    joints = deserialize_message(states[-1][1], JointState)
    assert list(joints.name) == ['q1', 'q2']
    backbone = deserialize_message(seen['messages']['/backbone'][-1][1], Path)
    published = bench.client.paths[-1]
    assert [(p.pose.position.x, p.pose.position.z) for p in backbone.poses] == \
        [(p.pose.position.x, p.pose.position.z) for p in published.poses]
    tip = MODEL.tip(*joints.position)
    assert backbone.header.frame_id == 'crossstrip_base'
    assert backbone.poses[-1].pose.position.x == pytest.approx(tip[0], abs=1e-9)
    assert backbone.poses[-1].pose.position.z == pytest.approx(tip[1], abs=1e-9)


def test_a_late_viewer_gets_a_latched_topics_last_message_and_a_stream_only_from_then():
    from diagnostic_msgs.msg import DiagnosticStatus
    from rclpy.serialization import deserialize_message
    from sensor_msgs.msg import JointState

    with LiveView(port=0) as server:
        server.add_topic('/driver_state', 'diagnostic_msgs/msg/DiagnosticStatus', latched=True)
        server.add_topic('/joint_states', 'sensor_msgs/msg/JointState')
        for state in ('starting', 'homing', 'ready'):
            server.log('/driver_state', _serialized(DiagnosticStatus(message=state)), 1)
        server.log('/joint_states', _serialized(JointState(name=['before'])), 2)
        assert server.counts == {'/driver_state': 0, '/joint_states': 0}    # no viewer yet
        sent = []

        def stream_once_latched(seen):
            # The replay came: a joint state now is the first the viewer can get.
            if '/driver_state' in seen['messages'] and not sent:
                sent.append(True)
                server.log('/joint_states', _serialized(JointState(name=['after'])), 3)
            return '/joint_states' in seen['messages']
        seen = view(server.url, ['/driver_state', '/joint_states'], 10.0,
                    until=stream_once_latched)
    states = seen['messages']['/driver_state']
    assert [deserialize_message(data, DiagnosticStatus).message for _, data in states] == \
        ['ready']
    assert states[0][0] == 1                        # its receive time, as it came
    joints = seen['messages']['/joint_states']
    assert [deserialize_message(data, JointState).name for _, data in joints] == [['after']]


def test_a_port_in_use_is_refused_naming_it():
    with LiveView(port=0) as first:
        with pytest.raises(LiveViewError, match=f'cannot listen on 127.0.0.1:{first.port}: '):
            LiveView(port=first.port)


@pytest.mark.parametrize('arguments, message', [
    (['--topics', 'joint_states', 'cmd_vel'], "unknown topics ['cmd_vel']"),
    (['--port', '70000'], '--port must be 0 ... 65535, got 70000'),
    (['--port', 'busy'], 'cannot listen on 127.0.0.1:'),
    (['--nice', '-1'], '--nice must be 0 ... 19, got -1'),
])
def test_bad_arguments_exit_2_with_one_line(capsys, arguments, message):
    with LiveView(port=0) as taken:
        arguments = [str(taken.port) if a == 'busy' else a for a in arguments]
        with pytest.raises(SystemExit) as stop:
            live_view.main(arguments if '--nice' in arguments else arguments + ['--nice', '0'])
    assert stop.value.code == 2
    err = capsys.readouterr().err
    assert message in err and err.count('\n') == 1, err


def _layout_topics(node, found):
    """Collect the topics a layout's panels name (topic keys and message paths)."""
    if isinstance(node, dict):
        for key, value in node.items():
            if key == 'topics' and isinstance(value, dict):
                found.update(value)
            elif key in ('value', 'topicPath', 'topicToRender') and isinstance(value, str):
                found.add(value.split('.', 1)[0])
            else:
                _layout_topics(value, found)
    elif isinstance(node, list):
        for value in node:
            _layout_topics(value, found)
    return found


def test_the_shipped_layout_is_the_generated_one_and_shows_only_served_topics():
    import json

    text = (ROOT / 'config' / 'foxglove_layout.json').read_text()
    assert text == foxglove_layout.layout_json(), \
        'regenerate: python -m crossstrip_ros.visualization.foxglove_layout ' \
        '> config/foxglove_layout.json'
    named = _layout_topics(json.loads(text), set())
    served = {'/' + topic for topic in TOPICS}
    assert {'/backbone', '/backbone_markers', '/tip_pose', '/joint_states', '/joint_command',
            '/goal_status', '/driver_state', '/diagnostics'} <= named <= served, named - served
    panels = {panel['panelType'] for panel in _panels(json.loads(text))}
    assert {'ThreeDee', 'Plot', 'StateTransitions'} <= panels
    three_d = next(p for p in _panels(json.loads(text)) if p['panelType'] == 'ThreeDee')
    assert three_d['config']['followTf'] == 'crossstrip_base'
    # A robot in a namespace: every topic under it.
    robot = _layout_topics(json.loads(foxglove_layout.layout_json('/robot')), set())
    assert robot == {'/robot' + topic for topic in named}


def _panels(node):
    if isinstance(node, dict):
        if 'panelType' in node:
            yield node
        for value in node.values():
            yield from _panels(value)
    elif isinstance(node, list):
        for value in node:
            yield from _panels(value)


@pytest.mark.lab
def test_live_view_serves_until_sigterm_and_says_what_it_served():
    """The executable as a process: its address said, a viewer served, a clean end."""
    import signal
    import subprocess
    import sys

    from crossstrip_testing.processes import environment

    process = subprocess.Popen([sys.executable, '-m', 'crossstrip_ros.clients.live_view',
                                '--port', '0', '--topics', 'driver_state'],
                               env=environment(), stdout=subprocess.PIPE, text=True)
    try:
        first = process.stdout.readline()
        assert first.startswith('live_view: 1 topics on ws://127.0.0.1:'), first
        url = first.split(' on ', 1)[1].split(' ', 1)[0]
        seen = view(url, [], 5.0, until=lambda seen: bool(seen['channels']))
        assert set(seen['channels']) == {'/driver_state'}
    finally:
        process.send_signal(signal.SIGTERM)
        out, _ = process.communicate(timeout=20)
    assert process.returncode == 0
    assert out.startswith('live_view: ') and 'messages served in' in out, out
