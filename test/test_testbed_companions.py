"""The testbed starts record and live_view beside itself and ends them after its own stop."""

import signal
import subprocess
import sys

from crossstrip_ros.demo import companions
from crossstrip_testing.foxglove_client import view
from crossstrip_testing.isolation import claim_port
from crossstrip_testing.processes import environment
import pytest


def test_the_testbeds_options_are_taken_before_ros_args_and_the_rest_left_for_ros():
    options, rest = companions.split_options(
        ['testbed', '--record', 's.mcap', '--live-view', '--ros-args', '-r', '__ns:=/robot',
         '-p', 'plant:=ideal'])
    assert (options.record, options.live_view, options.live_view_port) == \
        ('s.mcap', True, 8765)
    assert rest == ['testbed', '--ros-args', '-r', '__ns:=/robot', '-p', 'plant:=ideal']
    assert companions._namespace_remaps(rest) == ['-r', '__ns:=/robot']
    assert companions._can_log(rest) == ''
    assert companions._can_log(['testbed', '--ros-args', '-p', 'can_log:=/tmp/b.log']) == \
        '/tmp/b.log'
    # After --ros-args nothing is the testbed's own (a ROS argument of the same spelling).
    options, rest = companions.split_options(['testbed', '--ros-args', '--record', 'x'])
    assert options.record == '' and rest == ['testbed', '--ros-args', '--record', 'x']


def _summary(path):
    """Return the MCAP file's summary (None if it has none: not ended cleanly)."""
    from mcap.reader import make_reader

    with open(path, 'rb') as stream:
        return make_reader(stream).get_summary()


def _decoded(path, topic):
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    with open(path, 'rb') as stream:
        reader = make_reader(stream, decoder_factories=[DecoderFactory()])
        return [decoded for _, _, _, decoded in reader.iter_decoded_messages(topics=[topic])]


@pytest.mark.lab
@pytest.mark.parametrize('signum', [signal.SIGINT, signal.SIGKILL])
def test_the_companions_record_and_serve_the_testbed_and_end_their_files(tmp_path, signum):
    path = tmp_path / 'session.mcap'
    port = claim_port()
    log = tmp_path / 'bus.log'
    testbed = subprocess.Popen(
        [sys.executable, '-m', 'crossstrip_ros.demo.testbed', '--record', str(path),
         '--live-view', '--live-view-port', str(port), '--ros-args', '-p', f'can_log:={log}'],
        env=environment(), stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        # The viewer connects once live_view listens; it sees the driver ready.
        seen = {}
        for _ in range(40):
            try:
                seen = view(f'ws://127.0.0.1:{port}', ['/driver_state'], 20.0,
                            until=lambda seen: '/driver_state' in seen['messages']
                            and _ready(seen))
                break
            except OSError:                 # not listening yet
                import time
                time.sleep(0.5)             # backoff: until live_view listens
        assert seen and _ready(seen), 'live_view never served a ready driver_state'
        # The recorder has opened its file (from then on a signal ends it cleanly; one that
        # comes while it still starts leaves no file, and that is not what this is about).
        import time
        deadline = time.monotonic() + 20.0
        while not (path.exists() and path.stat().st_size) and time.monotonic() < deadline:
            time.sleep(0.05)                # pace: of checking, to a deadline
    finally:
        testbed.send_signal(signum)
        testbed.wait(30)
    # The recorder ends its file in either case: after the testbed's stop (SIGINT), or at
    # the SIGTERM the kernel sends it when the testbed dies (SIGKILL).
    assert _no_companion_left(path, port), 'record or live_view outlived the testbed'
    assert _summary(path) is not None, 'the recording was not ended cleanly'
    states = [status.message for status in _decoded(path, '/driver_state')]
    if signum == signal.SIGINT:
        assert 'ready' in states, states
        # Ended after the testbed's own stop: the drives' shutdown is in the recording, and
        # the driver's CAN log to its end (the last frames: its NMT stop). (Killed, the
        # testbed may take its recorder with it before that has heard anything: only its
        # file's clean end is judged then.)
        assert states[-1] in ('stopping', 'stopped'), states[-5:]
        import can

        frames = _decoded(path, '/can/frames')
        assert len(frames) == len(list(can.LogReader(str(log)))) > 100
        assert {frame.id for frame in frames} >= {0x000, 0x77F, 0x701, 0x702, 0x181}


def _ready(seen):
    from diagnostic_msgs.msg import DiagnosticStatus
    from rclpy.serialization import deserialize_message

    return any(deserialize_message(data, DiagnosticStatus).message == 'ready'
               for _, data in seen['messages'].get('/driver_state', ()))


def _command_lines():
    """Return the command line of every process (from /proc: ps cuts long lines to a width)."""
    import os

    lines = []
    for pid in filter(str.isdigit, os.listdir('/proc')):
        try:
            with open(f'/proc/{pid}/cmdline', 'rb') as cmdline:
                lines.append(cmdline.read().replace(b'\0', b' ').decode(errors='replace'))
        except OSError:
            continue                        # it ended meanwhile
    return lines


def _no_companion_left(path, port):
    """Return True once no record of ``path`` nor live_view on ``port`` runs (20 s at most)."""
    import time

    deadline = time.monotonic() + 20.0
    while time.monotonic() < deadline:
        listed = _command_lines()
        if not any(str(path) in line or f'--port {port}' in line for line in listed):
            return True
        time.sleep(0.1)                     # pace: of checking, to a deadline
    return False
