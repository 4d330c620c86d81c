"""
Where a stall comes from: the gaps of each link of the chain, on a quiet machine and under load.

Two set-ups: the lab's processes on a loopback python-can-remote hub (slide_sim, the driver,
the kinematics and the trajectory nodes), and the one-process testbed (the physical robot and
its tracker; its bus is inside it, so no heartbeat row). Each runs random reachable tip goals
one after another; this process records each link's lateness, counted per minute over 50,
100, 250 and 500 ms, with the longest:

- ``heartbeat``: our heartbeat frames on the bus (hub time stamps), each interval beyond their
  median -- the driver's heartbeat thread, withheld while the control cycle stalls;
- ``cycle``: the stamps of ``joint_states`` (the cycle stamps each as it reads the feedback),
  each interval beyond their median -- the driver's cycle itself;
- ``delivery``: ``joint_states`` received here minus its stamp -- the publication, DDS and
  this process's executor;
- ``kinematics``: ``tip_pose`` received minus its stamp (the joint state's) -- the kinematics
  node's executor on top of the delivery;
- ``trajectory executor`` and ``driver executor``: a parameter read (``get_parameters``) every
  100 ms, its round trip -- each node's executor, where its goals and services are served;
- ``recorder``: this process's own 5 ms sleep, beyond 5 ms -- what the bench itself adds.

Loads: none, two busy processes (python3 -c 'while True: pass'), and a second testbed (the
one-process stack, idle, in a domain of its own). The target is the issue's: no gap of a link
over 250 ms (the recorder's own row is the baseline).
Run: python bench/bench_gaps.py [--minutes 1] [--quick]
"""

import argparse
from contextlib import ExitStack
import os
import random
import subprocess
import sys
import threading
import time

os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')

import _source_tree  # noqa: E402, F401 - the package and test/ on sys.path
import can  # noqa: E402
from crossstrip_ros.clients import spinning  # noqa: E402
from crossstrip_ros.interpreter import SWITCH_INTERVAL  # noqa: E402
from crossstrip_ros.kinematics import CrossStripModel  # noqa: E402
from crossstrip_ros.nodes import qos  # noqa: E402
from crossstrip_testing import Client, Recorder  # noqa: E402
from crossstrip_testing.isolation import claim_domain  # noqa: E402
from crossstrip_testing.processes import busy, driver_on_hub, Hub, start_node, \
    start_slide_sim, stop  # noqa: E402
from crossstrip_testing.verdicts import add_quick_option, quiet_logs, Table  # noqa: E402
from geometry_msgs.msg import PoseStamped  # noqa: E402
import numpy as np  # noqa: E402
from rcl_interfaces.srv import GetParameters  # noqa: E402
import rclpy  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402

MODEL = CrossStripModel()
THRESHOLDS = (0.05, 0.1, 0.25, 0.5)     # s
TARGET = 0.25                           # s: no gap of a link beyond it
HEARTBEAT_ID = 0x77F                    # the driver's (node 127) heartbeat
PROBE_PERIOD = 0.1                      # s between parameter reads of a node
SLEEP = 0.005                           # s: the recorder's own probe


def _stamp(header):
    return header.stamp.sec + header.stamp.nanosec * 1e-9


class Timings:
    """The bench's timing subscriptions and parameter probes (on a node of its own)."""

    def __init__(self, context):
        self.node = rclpy.create_node('bench_gaps', context=context)
        self.states, self.tips = [], []          # (received, stamp)
        self.round_trips = {'trajectory executor': [], 'driver executor': []}
        self.node.create_subscription(JointState, 'joint_states', self._on_state,
                                      qos.JOINT_STATES)
        self.node.create_subscription(PoseStamped, 'tip_pose', self._on_tip, qos.LATCHED)
        self._probes = {
            'trajectory executor': self.node.create_client(
                GetParameters, 'crossstrip_trajectory/get_parameters'),
            'driver executor': self.node.create_client(
                GetParameters, 'crossstrip_driver/get_parameters')}
        self._pending = {}
        self.recording = False
        self.node.create_timer(PROBE_PERIOD, self._probe)

    def _now(self):
        return time.time()

    def _on_state(self, msg):
        if self.recording:
            self.states.append((self._now(), _stamp(msg.header)))

    def _on_tip(self, msg):
        if self.recording:
            self.tips.append((self._now(), _stamp(msg.header)))

    def _probe(self):
        for name, client in self._probes.items():
            if not self.recording or name in self._pending or not client.service_is_ready():
                continue
            sent = time.monotonic()
            future = client.call_async(GetParameters.Request(names=['use_sim_time']))
            self._pending[name] = future
            future.add_done_callback(lambda _, name=name, sent=sent: self._answered(name, sent))

    def _answered(self, name, sent):
        self._pending.pop(name, None)
        if self.recording:
            self.round_trips[name].append(time.monotonic() - sent)

    def ready(self):
        """Return True once both nodes' parameter services answer."""
        return all(client.service_is_ready() for client in self._probes.values())


def sleep_probe(stop_event, lateness):
    """Record this process's own 5 ms sleeps beyond 5 ms until ``stop_event``."""
    while not stop_event.is_set():
        start = time.monotonic()
        time.sleep(SLEEP)                   # pace: the probe's own period
        lateness.append(time.monotonic() - start - SLEEP)


def beyond_period(times):
    """Return each interval of ``times`` beyond their median (the stream's own period)."""
    intervals = np.diff(np.sort(np.asarray(times, dtype=float)))
    return list(intervals - np.median(intervals)) if len(intervals) else []


def lateness_of(timings, heartbeats, own):
    """Return {link: [lateness, s]} from what was recorded."""
    return {
        'heartbeat': beyond_period(heartbeats),
        'cycle': beyond_period([stamp for _, stamp in timings.states]),
        'delivery': [received - stamp for received, stamp in timings.states],
        'kinematics': [received - stamp for received, stamp in timings.tips],
        **timings.round_trips,
        'recorder': own}


def run_goals(client, seconds):
    """Send random reachable tip goals one after another for ``seconds``; return the outcomes."""
    rng = random.Random(2015)
    outcomes = []
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        x, z = MODEL.tip(rng.uniform(-0.003, 0.003), rng.uniform(0.022, 0.048))
        goal = client.send_goal(float(x), float(z))
        deadline = time.monotonic() + 60.0
        while client.terminal(goal) is None and time.monotonic() < deadline:
            time.sleep(0.01)                # pace: of the probe
        terminal = client.terminal(goal)
        outcomes.append(terminal.message if terminal is not None else 'no outcome')
    return outcomes


def start_lab(stack, setup):
    """Start the set-up's processes; return the CAN recorder of the hub (None: the testbed)."""
    if setup == 'testbed':
        testbed = start_node('testbed', stderr=subprocess.DEVNULL)
        stack.callback(lambda: stop(testbed))
        return None
    hub = stack.enter_context(Hub())
    processes = [start_slide_sim(hub.url, stderr=subprocess.DEVNULL),
                 start_node('kinematics', stderr=subprocess.DEVNULL),
                 start_node('trajectory', stderr=subprocess.DEVNULL),
                 driver_on_hub(hub.url, stderr=subprocess.DEVNULL)]
    stack.callback(lambda: [stop(p) for p in processes])
    bus = can.Bus(interface='remote', channel=hub.url)
    stack.callback(bus.shutdown)
    recorder = Recorder()
    notifier = can.Notifier(bus, [recorder], timeout=0.05)
    stack.callback(notifier.stop)
    return recorder


def measure(seconds, setup):
    """Run the set-up with goals for ``seconds``; return ({link: lateness}, outcomes, minutes)."""
    with ExitStack() as stack:
        recorder = start_lab(stack, setup)
        context = rclpy.Context()
        rclpy.init(context=context)
        stack.callback(lambda: rclpy.try_shutdown(context=context))
        client, timings = Client(context, 'gaps_client'), Timings(context)
        executor = SingleThreadedExecutor(context=context)
        for node in (client.node, timings.node):
            executor.add_node(node)
        stack.callback(executor.shutdown)
        stack.enter_context(spinning(executor))
        deadline = time.monotonic() + 60.0
        while not (client.driver_ready and timings.ready()
                   and client.goals.get_subscription_count() > 0) \
                and time.monotonic() < deadline:
            time.sleep(0.05)                # pace: of the probe, to a deadline
        if time.monotonic() >= deadline:
            raise RuntimeError('the lab did not come up within 60 s')
        own, stop_probe = [], threading.Event()
        probe = threading.Thread(target=sleep_probe, args=(stop_probe, own), daemon=True)
        mark = len(recorder.stamped(HEARTBEAT_ID)) if recorder else 0
        timings.recording = True
        started = time.monotonic()
        probe.start()
        outcomes = run_goals(client, seconds)
        timings.recording = False
        stop_probe.set()
        probe.join(1.0)
        minutes = (time.monotonic() - started) / 60.0
        heartbeats = [stamp for stamp, _ in recorder.stamped(HEARTBEAT_ID)][mark:] \
            if recorder else []
        return lateness_of(timings, heartbeats, own), outcomes, minutes


def second_testbed():
    """Start the one-process testbed in a domain of its own; return it as a list."""
    return [start_node('testbed', stderr=subprocess.DEVNULL,
                       env={'ROS_DOMAIN_ID': str(claim_domain())})]


LOADS = {'none': list, 'two busy processes': lambda: busy(2), 'a second testbed': second_testbed}


def rows_of(setup, load, links, minutes):
    """Return the table rows of one load."""
    rows = []
    for link, lateness in links.items():
        if link == 'heartbeat' and not lateness:
            continue                        # the testbed's bus is inside its process
        per_minute = [sum(late > t for late in lateness) / minutes for t in THRESHOLDS]
        longest = max(lateness, default=float('nan'))
        verdict = '(baseline)' if link == 'recorder' else \
            ('PASS' if lateness and longest <= TARGET else 'MISS')
        rows.append([setup, link, load, *(f'{n:.1f}' for n in per_minute),
                     f'{longest * 1e3:.0f} ms ({len(lateness)})', verdict])
    return rows


def main():
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('--minutes', type=float, default=1.0, help='of goals per load')
    add_quick_option(parser)
    arguments = parser.parse_args()
    quiet_logs()
    # The bench receives as our nodes do: with their interpreter hand-off, not Python's 5 ms.
    sys.setswitchinterval(SWITCH_INTERVAL)
    seconds = 8.0 if arguments.quick else 60.0 * arguments.minutes
    runs = [('lab', 'none')] if arguments.quick else \
        [(setup, load) for setup in ('lab', 'testbed') for load in LOADS]
    table = Table('set-up', 'link', 'load', '> 50 ms /min', '> 100 ms /min', '> 250 ms /min',
                  '> 500 ms /min', 'longest (samples)', f'target: none > {TARGET * 1e3:.0f} ms')
    summaries = []
    for setup, load in runs:
        extra = LOADS[load]()
        try:
            if extra:
                time.sleep(5.0)             # window: the load's own start-up is not measured
            links, outcomes, minutes = measure(seconds, setup)
        finally:
            for process in extra:
                stop(process)
        for row in rows_of(setup, load, links, minutes):
            table.add(*row)
        summaries.append(f'{setup}, {load}: {outcomes.count("succeeded")} of {len(outcomes)} '
                         'goals succeeded')
    table.show()
    for summary in summaries:
        print(f'  {summary}')


if __name__ == '__main__':
    main()
