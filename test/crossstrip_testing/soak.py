"""
The soak: a random stream of goals, preemptions and cancels on the testbed.

Counts goals sent, terminal states per kind, lost goals (no terminal state), goals with more
than one terminal state, crashes (exceptions out of any callback), resident memory at start
and end, and CAN frames per second. ``make test`` runs it for 60 s (test_soak.py);
``bench/soak.py`` for as long as asked.
"""

import collections
import math
import random
import threading
import time
import uuid

import can
from crossstrip_ros.driver.state import DriverState
from crossstrip_ros.kinematics import CrossStripModel
from crossstrip_ros.nodes import qos
from crossstrip_ros.trajectory.goals import TERMINAL
from crossstrip_testing.rig import FAST_MOTION, Rig
from diagnostic_msgs.msg import DiagnosticStatus
from geometry_msgs.msg import PointStamped
from std_srvs.srv import Trigger

MODEL = CrossStripModel()


def resident_mb():
    """Return this process's resident memory (MB)."""
    with open('/proc/self/status') as status:
        for line in status:
            if line.startswith('VmRSS:'):
                return int(line.split()[1]) / 1024.0
    return math.nan


class _FrameCounter(can.Listener):
    def __init__(self):
        self.count = 0

    def on_message_received(self, msg):
        self.count += 1


def _random_goal(rng, number):
    """Return (kind, goal) of the soak's mix: 65 % reachable, 10 % unreachable, ..."""
    goal = PointStamped()
    goal.header.stamp.sec, goal.header.stamp.nanosec = number, rng.randrange(10 ** 9)
    goal.header.frame_id = 'crossstrip_base'
    action = rng.random()
    if action < 0.65:
        kind = 'reachable'
        x, z = MODEL.tip(rng.uniform(-0.004, 0.004), rng.uniform(0.02, 0.05))
    elif action < 0.75:
        kind = 'unreachable'
        x, z = rng.uniform(-0.06, 0.06), rng.uniform(0.0, 0.09)
    elif action < 0.8:
        kind = 'invalid'
        x, z = rng.choice([(math.nan, 0.07), (0.0, math.inf), (1e300, -1e300)])
        goal.header.frame_id = rng.choice(['crossstrip_base', 'world'])
    else:
        kind = 'reachable, then preempted or canceled'
        x, z = MODEL.tip(rng.uniform(-0.004, 0.004), rng.uniform(0.02, 0.05))
    goal.point.x, goal.point.z = float(x), float(z)
    return kind, goal


def soak(seconds, seed=1, progress=print):
    """Run the soak for ``seconds``; return its figures as a dict."""
    rng = random.Random(seed)
    rig = Rig(f'soak-{uuid.uuid4().hex[:8]}', 'system', parameters=FAST_MOTION,
              fast_supervision=False).ready()
    statuses = collections.defaultdict(list)
    arrived = threading.Condition()
    crashes = []

    def on_status(msg):
        with arrived:
            statuses[msg.hardware_id].append(msg.message)
            arrived.notify_all()

    rig.client.node.create_subscription(DiagnosticStatus, 'goal_status', on_status,
                                        qos.GOAL_STATUS)
    cancel = rig.client.service(Trigger, 'crossstrip_trajectory/cancel')
    running = threading.Event()
    running.set()

    def spin():
        while running.is_set():
            try:
                rig.executor.spin_once(timeout_sec=0.05)
            except Exception as error:      # noqa: B902 - counted as a crash and reported
                crashes.append(repr(error))

    thread = threading.Thread(target=spin, daemon=True)
    thread.start()
    frames = _FrameCounter()
    bus = can.Bus(interface='virtual', channel=rig.channel)
    notifier = can.Notifier(bus, [frames], timeout=0.05)
    sent, kinds = [], collections.Counter()

    def ended(goal_ids):
        return all(any(s in TERMINAL for s in statuses[g]) for g in goal_ids)

    try:
        memory_start, frames_start, start = resident_mb(), frames.count, time.monotonic()
        number, next_report = 0, start + 10.0
        while time.monotonic() - start < seconds:
            number += 1
            kind, goal = _random_goal(rng, number)
            goal_id = f'{goal.header.stamp.sec}.{goal.header.stamp.nanosec:09d}'
            sent.append(goal_id)
            kinds[kind] += 1
            rig.client.goals.publish(goal)
            if kind.startswith('reachable,'):
                # It runs for a random while; then it is canceled, or the next goal preempts it.
                time.sleep(rng.uniform(0.05, 0.6))     # pace: a user's, at random
                if rng.random() < 0.5:
                    cancel.call_async(Trigger.Request())
                continue
            with arrived:
                arrived.wait_for(lambda: ended([goal_id]), 20.0)
            if time.monotonic() > next_report:
                next_report += 10.0
                progress(f'  {time.monotonic() - start:5.0f} s: {len(sent)} goals sent')
        elapsed = time.monotonic() - start
        with arrived:                # every goal must come to exactly one end
            arrived.wait_for(lambda: ended(sent), 20.0)
        memory_end, frame_rate = resident_mb(), (frames.count - frames_start) / elapsed
        driver_state, driver_fault = rig.master.state, rig.master.fault
        longest_gap, consumer_timeout = rig.master.awake.longest_gap, \
            rig.master.config.consumer_timeout
    finally:
        running.clear()
        thread.join(5.0)
        notifier.stop()
        bus.shutdown()
        rig.close()
    with arrived:
        ends = {g: [s for s in statuses[g] if s in TERMINAL] for g in sent}
    by_state = collections.Counter(end[0] for end in ends.values() if end)
    return {'seconds': elapsed, 'sent': len(sent), 'kinds': dict(kinds),
            'terminal': dict(by_state), 'lost': [g for g, end in ends.items() if not end],
            'doubled': [g for g, end in ends.items() if len(end) > 1], 'crashes': crashes,
            'memory_start': memory_start, 'memory_end': memory_end, 'frame_rate': frame_rate,
            'driver_ready': driver_state is DriverState.READY, 'driver_fault': driver_fault,
            'longest_cycle_gap': longest_gap, 'consumer_timeout': consumer_timeout}


def stalled_into_a_fault(result):
    """
    Return True if the driver faulted because this whole process stalled.

    The drives are simulated in the soak's process: a stall of it longer than their heartbeat
    consumer time (seen once on a loaded machine) faults them on the missing heartbeat,
    as a stalled master faults real drives. That is the right reaction, not a lost driver.
    """
    return 'heartbeat' in (result['driver_fault'] or '') and \
        result['longest_cycle_gap'] > result['consumer_timeout']
