"""
What recording and the live view cost the robot (issue 38): the testbed with and without them.

For each load (none, two busy processes): the testbed process, then the same random
reachable tip goals with nothing beside it, with ``record`` (every topic) running as a process
of its own, and with ``live_view`` (every topic) and a Foxglove viewer subscribed to all of
them (a process of the tests' own, :mod:`crossstrip_testing.foxglove_client`). Measured at a
client here: the joint_states rate, the driver's cycle (the joint states' stamps, their longest
interval beyond the period), each goal's time from sent to its terminal state; the file's size
per minute, the messages the viewer got per second. Each set-up runs ``--repeats`` times,
interleaved, and the medians are judged (one run's longest gap is whatever the machine did
that half-minute). Target: neither changes the robot's figures by more than noise (rate at
least 99 % of the baseline's, the cycle's longest gap under 50 ms or under 1.5 times the
baseline's -- beside two busy processes the baseline's own is longer -- goal time within
5 %), baseline and companion in the same run. Beside the busy processes each companion also
runs with --nice 10, what a lower priority buys; for ``record``, how many of the joint states
the client saw the file kept.
Run: python bench/bench_record.py [--goals 6] [--repeats 3] [--quick]
"""

import argparse
from contextlib import ExitStack
import json
import os
import signal
import subprocess
import sys
import tempfile
import time

os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')

import _source_tree  # noqa: E402, F401 - the package and test/ on sys.path
from crossstrip_ros.interpreter import OBSERVER_NICENESS, SWITCH_INTERVAL  # noqa: E402
from crossstrip_ros.nodes import qos  # noqa: E402
from crossstrip_testing.isolation import claim_port  # noqa: E402
from crossstrip_testing.plant_loop import reachable_goals  # noqa: E402
from crossstrip_testing.processes import busy, environment, SOURCE_ROOT, stop, \
    testbed_process_client  # noqa: E402
from crossstrip_testing.verdicts import add_quick_option, quiet_logs, Table  # noqa: E402
import numpy as np  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402

PARAMS = os.path.join(SOURCE_ROOT, 'config', 'crossstrip.yaml')


def _recorded_stamps(path):
    """Return the header stamps (s) of the joint states in the recording."""
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    with open(path, 'rb') as stream:
        reader = make_reader(stream, decoder_factories=[DecoderFactory()])
        return {round(m.header.stamp.sec + m.header.stamp.nanosec * 1e-9, 6) for _, _, _, m
                in reader.iter_decoded_messages(topics=['/joint_states'])}


def _companion(stack, kind, niceness, recording):
    """Start ``record`` or ``live_view`` with a viewer; return what reads its own figures."""
    if kind == 'record':
        recorder = subprocess.Popen(
            [sys.executable, '-m', 'crossstrip_ros.clients.record', '--out', recording,
             '--nice', str(niceness)],
            env=environment(), stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        stack.callback(lambda: stop(recorder, signal.SIGINT))

        def recorded(seconds, window):
            stop(recorder, signal.SIGINT)       # the file ends cleanly
            seen = {round(stamp, 6) for stamp in window}
            kept = len(seen & _recorded_stamps(recording)) / max(len(seen), 1)
            return f'{os.path.getsize(recording) / seconds * 60.0 / 1e6:.2f} MB/min, ' \
                   f'{kept * 100:.1f} % kept'
        return recorded
    port = claim_port()
    server = subprocess.Popen(
        [sys.executable, '-m', 'crossstrip_ros.clients.live_view', '--port', str(port),
         '--nice', str(niceness)],
        env=environment(), stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    stack.callback(lambda: stop(server))
    time.sleep(2.0)                         # window: live_view listening and matched
    viewer = subprocess.Popen(
        [sys.executable, '-m', 'crossstrip_testing.foxglove_client', f'ws://127.0.0.1:{port}',
         '3600'], env=environment(PYTHONPATH=os.pathsep.join(sys.path)),
        stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
    stack.callback(lambda: stop(viewer))

    def viewed(seconds, window):
        viewer.send_signal(signal.SIGINT)
        out, _ = viewer.communicate(timeout=20)
        counts = json.loads(out.strip().splitlines()[-1]) if out.strip() else {}
        return f'{sum(counts.values()) / seconds:.0f} msgs/s to the viewer'
    return viewed


def run(goals, kind=None, niceness=0, recording=None):
    """Run the goals on a fresh testbed, ``kind`` (record, live_view) beside; the figures."""
    with ExitStack() as stack:
        client = testbed_process_client(stack, 'bench_record', '--params-file', PARAMS)
        stamps = []
        client.node.create_subscription(
            JointState, 'joint_states', lambda msg: stamps.append(
                (time.monotonic(), msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9)),
            qos.JOINT_STATES)
        figure = None
        if kind is not None:
            figure = _companion(stack, kind, niceness, recording)
            time.sleep(3.0)                 # window: the companion's start and matching
        started = time.monotonic()
        times, outcomes = [], []
        for x, z in goals:
            sent = time.monotonic()
            goal = client.send_goal(x, z)
            while client.terminal(goal) is None and time.monotonic() - sent < 60.0:
                time.sleep(0.01)            # pace: of the probe
            terminal = client.terminal(goal)
            times.append(time.monotonic() - sent)
            outcomes.append(terminal.message if terminal is not None else 'no outcome')
        seconds = time.monotonic() - started
        window = [stamp for received, stamp in stamps if received >= started]
        intervals = np.diff(window)
        own = figure(seconds, window) if figure is not None else ''

        return {'rate': len(window) / seconds, 'gap': float(np.max(intervals - np.median(
            intervals))), 'goal': float(np.mean(times)), 'succeeded': outcomes.count(
            'succeeded'), 'goals': len(outcomes), 'own': own}


def _median(runs, key):
    return float(np.median([figures[key] for figures in runs]))


def main():
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('--goals', type=int, default=6, help='goals per run (default 6)')
    parser.add_argument('--repeats', type=int, default=3,
                        help='runs of each set-up, interleaved; medians shown (default 3)')
    add_quick_option(parser)
    arguments = parser.parse_args()
    quiet_logs()
    sys.setswitchinterval(SWITCH_INTERVAL)
    goals = reachable_goals(2 if arguments.quick else arguments.goals, seed=38)
    repeats = 1 if arguments.quick else arguments.repeats
    loads = {'none': 0} if arguments.quick else {'none': 0, 'two busy processes': 2}
    table = Table('load', 'beside', 'joint_states /s', 'cycle: longest gap', 'goal time',
                  'goals succeeded', "the companion's own", 'verdict')
    kinds = [('record', 'record', OBSERVER_NICENESS),
             ('live_view + viewer', 'live_view', OBSERVER_NICENESS)]
    # A lower priority can only matter where the cores are taken.
    lowered = [('record --nice 10', 'record', 10),
               ('live_view --nice 10 + viewer', 'live_view', 10)]
    with tempfile.TemporaryDirectory() as folder:
        for load, count in loads.items():
            beside = busy(count)
            setups = [('nothing', None, 0)] + kinds + (lowered if count else [])
            runs = {name: [] for name, _, _ in setups}
            try:
                for repeat in range(repeats):       # interleaved: drift shared by all
                    for name, kind, niceness in setups:
                        runs[name].append(run(goals, kind, niceness, os.path.join(
                            folder, f'{count}-{niceness}-{repeat}.mcap')))
            finally:
                for process in beside:
                    stop(process)
            baseline = {key: _median(runs['nothing'], key) for key in ('rate', 'gap', 'goal')}
            for name, done in runs.items():
                figures = {key: _median(done, key) for key in ('rate', 'gap', 'goal')}
                verdict = '(baseline)' if name == 'nothing' else (
                    'PASS' if figures['rate'] >= 0.99 * baseline['rate']
                    and figures['gap'] < max(0.05, 1.5 * baseline['gap'])
                    and figures['goal'] <= 1.05 * baseline['goal'] else 'MISS')
                gaps = '/'.join(f"{each['gap'] * 1e3:.0f}" for each in done)
                table.add(load, name, f"{figures['rate']:.1f}",
                          f"{figures['gap'] * 1e3:.0f} ms ({gaps})",
                          f"{figures['goal']:.2f} s",
                          f"{sum(each['succeeded'] for each in done)} of "
                          f"{sum(each['goals'] for each in done)}",
                          '; '.join(each['own'] for each in done if each['own']), verdict)
    table.show()


if __name__ == '__main__':
    main()
