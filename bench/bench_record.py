"""
What recording costs the robot (issue 38): the testbed with and without ``record`` beside it.

For each load (none, two busy processes): the testbed process, then the same random
reachable tip goals with no recorder and with ``record`` (every topic) running as a process of
its own. Measured at a client here: the joint_states rate, the driver's cycle (the joint
states' stamps, their longest interval beyond the period), each goal's time from sent to its
terminal state; and the file's size per minute. Target: recording changes none of the robot's
figures by more than noise (rate within 1 %, the cycle's longest gap under 50 ms, goal time
within 5 %), baseline and recording in the same run.
Run: python bench/bench_record.py [--goals 6] [--quick]
"""

import argparse
from contextlib import ExitStack
import os
import signal
import subprocess
import sys
import tempfile
import time

os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')

import _source_tree  # noqa: E402, F401 - the package and test/ on sys.path
from crossstrip_ros.interpreter import SWITCH_INTERVAL  # noqa: E402
from crossstrip_ros.nodes import qos  # noqa: E402
from crossstrip_testing.plant_loop import reachable_goals  # noqa: E402
from crossstrip_testing.processes import busy, environment, SOURCE_ROOT, stop, \
    testbed_process_client  # noqa: E402
from crossstrip_testing.verdicts import add_quick_option, quiet_logs, Table  # noqa: E402
import numpy as np  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402

PARAMS = os.path.join(SOURCE_ROOT, 'config', 'crossstrip.yaml')


def run(goals, recording):
    """Run the goals on a fresh testbed; return the figures (and the file's, if recorded)."""
    with ExitStack() as stack:
        client = testbed_process_client(stack, 'bench_record', '--params-file', PARAMS)
        stamps = []
        client.node.create_subscription(
            JointState, 'joint_states', lambda msg: stamps.append(
                (time.monotonic(), msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9)),
            qos.JOINT_STATES)
        recorder = None
        if recording:
            recorder = subprocess.Popen(
                [sys.executable, '-m', 'crossstrip_ros.clients.record', '--out', recording],
                env=environment(), stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
            stack.callback(lambda: stop(recorder, signal.SIGINT))
            time.sleep(3.0)                 # window: the recorder's start and matching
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
        if recorder is not None:
            stop(recorder, signal.SIGINT)     # the file ends cleanly
        size = os.path.getsize(recording) if recording else 0
        return {'rate': len(window) / seconds, 'gap': float(np.max(intervals - np.median(
            intervals))), 'goal': float(np.mean(times)), 'succeeded': outcomes.count(
            'succeeded'), 'goals': len(outcomes), 'per_minute': size / seconds * 60.0}


def main():
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('--goals', type=int, default=6, help='goals per run (default 6)')
    add_quick_option(parser)
    arguments = parser.parse_args()
    quiet_logs()
    sys.setswitchinterval(SWITCH_INTERVAL)
    goals = reachable_goals(2 if arguments.quick else arguments.goals, seed=38)
    loads = {'none': 0} if arguments.quick else {'none': 0, 'two busy processes': 2}
    table = Table('load', 'record', 'joint_states /s', 'cycle: longest gap', 'goal time',
                  'goals succeeded', 'file per minute', 'verdict')
    with tempfile.TemporaryDirectory() as folder:
        for load, count in loads.items():
            beside = busy(count)
            try:
                baseline = run(goals, None)
                recorded = run(goals, os.path.join(folder, f'{count}.mcap'))
            finally:
                for process in beside:
                    stop(process)
            for name, figures in (('off', baseline), ('on', recorded)):
                verdict = '(baseline)' if name == 'off' else (
                    'PASS' if abs(figures['rate'] / baseline['rate'] - 1.0) <= 0.01
                    and figures['gap'] < 0.05
                    and figures['goal'] <= 1.05 * baseline['goal'] else 'MISS')
                table.add(load, name, f"{figures['rate']:.1f}", f"{figures['gap'] * 1e3:.0f} ms",
                          f"{figures['goal']:.2f} s", f"{figures['succeeded']} of "
                          f"{figures['goals']}", f"{figures['per_minute'] / 1e6:.2f} MB"
                          if name == 'on' else '', verdict)
    table.show()


if __name__ == '__main__':
    main()
