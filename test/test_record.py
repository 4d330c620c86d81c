"""``record``: a session of the running stack into MCAP, read back by the mcap libraries."""

import threading
import time

from crossstrip_ros.clients import record, session_report, spinning
from crossstrip_ros.kinematics import CrossStripModel
from crossstrip_testing import values
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
import pytest

MODEL = CrossStripModel()
TERMINAL = ('succeeded', 'rejected', 'aborted', 'preempted', 'canceled')


def read_back(path):
    """Return {topic: [(message record, decoded message)]} and the channels, by mcap_ros2."""
    with open(path, 'rb') as stream:
        reader = make_reader(stream, decoder_factories=[DecoderFactory()])
        summary = reader.get_summary()
        topics = {}
        # The action's feedback type (MoveTip_FeedbackMessage) is one mcap_ros2 cannot parse
        # by its name (doc/recording.md): the rest is decoded.
        decodable = [channel.topic for channel in summary.channels.values()
                     if '_action/feedback' not in channel.topic]
        for _, channel, message, decoded in reader.iter_decoded_messages(topics=decodable):
            topics.setdefault(channel.topic, []).append((message, decoded))
    return topics, summary


def test_a_goal_on_the_testbed_is_recorded_on_every_topic_it_moves(rig, tmp_path, capsys):
    bench = rig('system', parameters={'tracker_seed': 2}).ready(30.0)
    x, z = (float(v) for v in MODEL.tip(0.002, 0.030))
    path = tmp_path / 'session.mcap'
    sent = []
    # The recorder is the one more subscriber of tip_goal (beside the trajectory node).
    listeners = bench.client.node.count_subscribers('/tip_goal')

    def goal_once_the_recorder_subscribes():
        deadline = time.monotonic() + 5.0
        while bench.client.node.count_subscribers('/tip_goal') <= listeners and \
                time.monotonic() < deadline:
            time.sleep(0.02)                # pace: of the probe, to a deadline
        sent.append(bench.client.send_goal(x, z))
    with spinning(bench.executor):
        threading.Thread(target=goal_once_the_recorder_subscribes, daemon=True).start()
        # --nice 0: in this process, which must not lose its priority for the tests after.
        assert record.main(['--out', str(path), '--duration', '12', '--nice', '0']) == 0
    assert sent and bench.client.terminal(sent[0]) is not None, 'the goal did not end in time'
    topics, summary = read_back(path)
    channels = {channel.topic for channel in summary.channels.values()}
    assert channels == {'/' + topic for topic in record.TOPICS}
    # The driver's joint states at its state_rate (100 Hz) over the 12 s, in order of receipt.
    states = topics['/joint_states']
    assert 900 <= len(states) <= 1300, len(states)
    times = [message.log_time for message, _ in states]
    assert times == sorted(times)
    assert all(message.publish_time <= message.log_time for message, _ in states)
    # The goal's states, in order, ending as the client saw it end.
    goal = [status.message for _, status in topics['/goal_status']
            if status.hardware_id == sent[0]]
    assert goal[0] == 'accepted' and goal[-1] == bench.client.terminal(sent[0]).message
    assert goal[-1] == 'succeeded' and sum(state in TERMINAL for state in goal) == 1
    assert topics['/tip_goal'] and topics['/joint_trajectory'] and topics['/tip_measured']
    # The last backbone as recorded and decoded by mcap_ros2 is the one the kinematics node
    # published (as rclpy decoded it here), and its tip is the model's at the last joints.
    recorded = topics['/backbone'][-1][1]
    published = bench.client.paths[-1]
    assert [(p.pose.position.x, p.pose.position.z) for p in recorded.poses] == \
        [(p.pose.position.x, p.pose.position.z) for p in published.poses]
    q1, q2 = states[-1][1].position
    tip = MODEL.tip(q1, q2)
    assert recorded.poses[-1].pose.position.x == pytest.approx(tip[0], abs=1e-9)
    assert recorded.poses[-1].pose.position.z == pytest.approx(tip[1], abs=1e-9)
    said = capsys.readouterr().out
    assert f'record: {path}: ' in said and 'joint_states ' in said
    # The session's report: the goal as the client saw it end, and a figure.
    report = tmp_path / 'report.png'
    assert session_report.main([str(path), '--out', str(report)]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[1] == 'goals: 1 (1 succeeded)', lines
    terminal = values(bench.client.terminal(sent[0]))
    assert lines[2].startswith(f'  goal {sent[0]} at ') and f'to ({x * 1e3:.2f}, ' \
        f'{z * 1e3:.2f}) mm: succeeded after ' in lines[2], lines[2]
    assert f"tip_error {float(terminal['tip_error']) * 1e3:.3f} mm" in lines[2], lines[2]
    assert lines[3] == 'driver: 0 faults or halts' and lines[4] == f'figure: {report}'
    assert report.stat().st_size > 20000


@pytest.mark.parametrize('arguments, message', [
    (['--topics', 'joint_states', 'cmd_vel'], "unknown topics ['cmd_vel']"),
    (['--duration', '-1'], '--duration must be >= 0, got -1.0'),
    (['--out', 'FILE/f.mcap'], 'cannot write '),
    (['--nice', '20'], '--nice must be 0 ... 19, got 20'),
])
def test_bad_arguments_exit_2_with_one_line(capsys, tmp_path, arguments, message):
    if arguments[-1] == 'FILE/f.mcap':     # a folder that is a file: no one can write there
        (tmp_path / 'FILE').write_text('')
        arguments = ['--out', str(tmp_path / 'FILE' / 'f.mcap')]
    if '--out' not in arguments:
        arguments = ['--out', 'unused.mcap'] + arguments
    with pytest.raises(SystemExit) as stop:
        record.main(arguments if '--nice' in arguments else arguments + ['--nice', '0'])
    assert stop.value.code == 2
    err = capsys.readouterr().err
    assert message in err and err.count('\n') == 1, err


def _start_recorder(path):
    import subprocess
    import sys
    from crossstrip_testing.processes import environment

    return subprocess.Popen([sys.executable, '-m', 'crossstrip_ros.clients.record', '--out',
                             str(path), '--topics', 'joint_states'], env=environment(),
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)


def _publish_until(context, count, size):
    """Publish ``count`` joint states of ``size`` positions once the recorder has matched."""
    import time

    import rclpy
    from crossstrip_ros.nodes import qos
    from sensor_msgs.msg import JointState

    node = rclpy.create_node('record_source', context=context)
    try:
        publisher = node.create_publisher(JointState, 'joint_states', qos.JOINT_STATES)
        deadline = time.monotonic() + 20.0
        while not publisher.get_subscription_count() and time.monotonic() < deadline:
            time.sleep(0.05)                # pace: of the probe, to a deadline
        assert publisher.get_subscription_count(), 'the recorder never subscribed'
        for number in range(count):
            msg = JointState(name=['q1', 'q2'], position=[float(number)] * size)
            msg.header.stamp.sec = number
            publisher.publish(msg)
            time.sleep(0.002)               # pace: a stream at up to 500 Hz
        time.sleep(0.5)                     # window: the last ones delivered before the end
    finally:
        node.destroy_node()


@pytest.mark.lab
def test_sigint_ends_the_file_cleanly_and_sigkill_leaves_its_chunks(
        context, tmp_path, capsys):
    import signal

    from mcap.reader import NonSeekingReader

    clean, killed = tmp_path / 'clean.mcap', tmp_path / 'killed.mcap'
    recorder = _start_recorder(clean)
    try:
        _publish_until(context, 500, 2)
        recorder.send_signal(signal.SIGINT)
        out, _ = recorder.communicate(timeout=20.0)
    finally:
        recorder.kill()
    assert recorder.returncode == 0, out
    topics, summary = read_back(clean)
    # From the first it took (the recorder's side of discovery may still be matching while
    # ours already sees it: seen, the first 0.3 s lost on a busy machine), every one, in
    # order, and the summary counts them.
    got = [decoded.header.stamp.sec for _, decoded in topics['/joint_states']]
    assert got == list(range(got[0], 500)) and len(got) >= 200, got[:5]
    assert summary.statistics.message_count == len(got)
    # Killed: no summary, no index; every finished chunk (256 kB) reads in order. 8 kB
    # messages: 600 of them are 4.8 MB, about 18 chunks; the open one is lost.
    recorder = _start_recorder(killed)
    try:
        _publish_until(context, 600, 1000)
        recorder.send_signal(signal.SIGKILL)
        recorder.wait(20.0)
    finally:
        recorder.kill()
    sequences, numbers = [], []
    with open(killed, 'rb') as stream:
        reader = NonSeekingReader(stream, decoder_factories=[DecoderFactory()])
        try:
            for _, _, message, decoded in reader.iter_decoded_messages(log_time_order=False):
                sequences.append(message.sequence)
                numbers.append(decoded.header.stamp.sec)    # the publisher's count
        except Exception:                   # noqa: B902 - the torn end: whatever mcap raises
            pass
    # Nothing of what it wrote is missing up to the last whole chunk (the file's own sequence
    # numbers), in the publisher's order; what is lost at the end is the chunk it was filling
    # (256 kB: 32 of these). A recorder starved beside busy processes may not have taken every
    # one at 500 Hz (its subscription keeps the last 10, as a ROS subscriber does): the
    # publisher's numbers rise, not necessarily by one (seen: 16 to 115 beside two busy ones).
    assert sequences == list(range(len(sequences))) and numbers, numbers[:3]
    assert all(a < b for a, b in zip(numbers, numbers[1:])) and len(numbers) >= 200, \
        (numbers[0], numbers[-1], len(numbers))
    assert 599 - numbers[-1] <= 256 * 1024 // 8000 + 1, (numbers[0], numbers[-1])
    # The report reads the cut file up to its last whole chunk, and says so.
    capsys.readouterr()
    assert session_report.main([str(killed), '--out', '']) == 0
    said = capsys.readouterr().out
    assert '(cut short: read up to its last whole chunk)' in said, said
