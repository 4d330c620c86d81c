"""
A stopped reader process against a publisher: how long a publish waits for it.

See doc/driver-threads.md.

A publisher process sends JointState on four reliable topics every 2 ms (a thread of its own);
a reader process takes them, 2 ms per message (a busy node that falls behind), and is stopped
(SIGSTOP) for 30 ms at random moments, over and over, as a stalled node on a lab PC is. The
publisher measures every publish call and the longest wait of its own main thread (Python's
lock: a publish that blocks in rclpy holds it, so every thread of the process waits with it).
The reader always runs as any LOCALHOST node does (rmw_fastrtps: shared memory and UDP); the
publisher once so too (the baseline) and once as the driver runs
(:func:`crossstrip_ros.nodes.discovery.announce_often`: UDP on loopback only). The target:
no publish of the driver's set-up waits 0.1 s or more.

Run: python bench/bench_stalled_peer.py [--runs 6] [--stops 600] [--quick]
(after source install/setup.bash: the interfaces)
"""

import argparse
import json
import os
import random
import signal
import subprocess
import sys
import threading
import time

os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')

import _source_tree  # noqa: E402, F401 - the package and test/ on sys.path
from crossstrip_testing.isolation import claim_domain  # noqa: E402
from crossstrip_testing.processes import dds_threads  # noqa: E402
from crossstrip_testing.verdicts import add_quick_option, report, Table, verdict  # noqa: E402

TOPICS = 4
PUBLISH_PERIOD = 0.002          # s between the publisher's rounds
READER_WORK = 0.002             # s the reader spends on each message
STOP = 0.03                     # s each stop of the reader lasts
BLOCKED = 0.1                   # s: a publish this long waited for the stopped reader
SET_UPS = ('LOCALHOST as rmw_fastrtps sets it up', "the driver's (announce_often)")


def _qos():
    from rclpy.qos import QoSProfile, ReliabilityPolicy

    return QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)


def reader():
    """Run the reader process: take every message, READER_WORK s each."""
    import rclpy
    from sensor_msgs.msg import JointState

    rclpy.init()
    node = rclpy.create_node('bench_stalled_reader')
    for number in range(TOPICS):
        node.create_subscription(JointState, f'bench_stalled_{number}',
                                 lambda _: time.sleep(READER_WORK), _qos())   # pace: its work
    rclpy.spin(node)


def publisher(stops, seed):
    """Run the publisher: publish while the reader is stopped ``stops`` times; print JSON."""
    import rclpy
    from sensor_msgs.msg import JointState

    environ = dict(os.environ)              # the reader's: plain LOCALHOST, before ours changes
    environ.pop('FASTRTPS_DEFAULT_PROFILES_FILE', None)
    environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    rclpy.init()
    node = rclpy.create_node('bench_stalled_publisher')
    publishers = [node.create_publisher(JointState, f'bench_stalled_{number}', _qos())
                  for number in range(TOPICS)]
    peer = subprocess.Popen([sys.executable, __file__, '--role', 'reader'], env=environ)
    try:
        deadline = time.monotonic() + 30.0
        while any(p.get_subscription_count() == 0 for p in publishers):
            if time.monotonic() > deadline:
                raise SystemExit('the reader never matched')
            time.sleep(0.05)                # backoff: discovery's time
        msg = JointState(name=['q1', 'q2'], position=[0.0, 0.0], velocity=[0.0, 0.0])
        calls, done = [], threading.Event()

        def publish():
            while not done.is_set():
                start = time.monotonic()
                for each in publishers:
                    each.publish(msg)
                calls.append(time.monotonic() - start)
                time.sleep(PUBLISH_PERIOD)  # pace: the publisher's rounds
        thread = threading.Thread(target=publish)
        thread.start()
        rng, longest, last = random.Random(seed), 0.0, time.monotonic()
        for _ in range(stops):
            time.sleep(rng.uniform(0.0, 0.01))          # pace: a stop at a random moment
            peer.send_signal(signal.SIGSTOP)
            time.sleep(STOP)                # duration: the stop itself, what is measured
            peer.send_signal(signal.SIGCONT)
            now = time.monotonic()
            longest, last = max(longest, now - last), now
        done.set()
        thread.join()
    finally:
        peer.kill()
        peer.wait()
    print(json.dumps({'calls': len(calls), 'blocked': sum(c >= BLOCKED for c in calls),
                      'longest': max(calls), 'main': longest,
                      'shm': any(name.startswith('dds.shm')
                                 for name in dds_threads(os.getpid()))}))


def run(set_up, stops, seed):
    """Run one publisher process in ``set_up`` (an index of SET_UPS); return its figures."""
    environ = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
    environ.pop('FASTRTPS_DEFAULT_PROFILES_FILE', None)
    if set_up == 1:
        from crossstrip_ros.nodes.discovery import announce_often
        announce_often(environ)
    done = subprocess.run([sys.executable, __file__, '--role', 'publisher', '--stops',
                           str(stops), '--seed', str(seed)], env=environ, capture_output=True,
                          text=True, timeout=600)
    lines = [line for line in done.stdout.splitlines() if line.startswith('{')]
    if done.returncode != 0 or not lines:
        raise RuntimeError(f'the publisher failed: {done.stderr[-2000:]}')
    return json.loads(lines[-1])


def main():
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--runs', type=int, default=6, help='runs of each set-up')
    parser.add_argument('--stops', type=int, default=600, help="the reader's stops per run")
    parser.add_argument('--role', choices=('bench', 'publisher', 'reader'), default='bench',
                        help=argparse.SUPPRESS)
    parser.add_argument('--seed', type=int, default=0, help=argparse.SUPPRESS)
    add_quick_option(parser)
    args = parser.parse_args()
    if args.role == 'reader':
        return reader()
    if args.role == 'publisher':
        return publisher(args.stops, args.seed)
    os.environ.setdefault('ROS_DOMAIN_ID', str(claim_domain()))
    runs, stops = (1, 60) if args.quick else (args.runs, args.stops)
    table = Table('set-up of the publisher', 'runs', 'shared memory', 'publishes',
                  f'waited >= {BLOCKED:g} s', 'longest publish', 'longest wait of its main '
                  'thread', 'target: none waits')
    totals = {}
    for set_up, name in enumerate(SET_UPS):
        figures = [run(set_up, stops, seed) for seed in range(runs)]
        blocked = sum(f['blocked'] for f in figures)
        totals[set_up] = blocked
        table.add(name, runs, 'yes' if any(f['shm'] for f in figures) else 'no',
                  sum(f['calls'] for f in figures), blocked,
                  f'{max(f["longest"] for f in figures) * 1e3:.1f} ms',
                  f'{max(f["main"] for f in figures) * 1e3:.1f} ms',
                  '(baseline)' if set_up == 0 else verdict(blocked == 0))
    report(f"publishes of the driver's set-up that waited for a stopped reader: {totals[1]} "
           f'(the baseline: {totals[0]}, {runs} runs of {stops} stops each)', 'none',
           totals[1] == 0)
    table.show()


if __name__ == '__main__':
    sys.exit(main())
