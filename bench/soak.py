"""
Soak the testbed with a random stream of goals, preemptions and cancels.

Reports goals sent, terminal states per kind, lost goals (no terminal state: must be 0), goals
with more than one terminal state (must be 0), crashes (exceptions in any callback: must be 0),
resident memory at start and end, and CAN frames per second. Exit status 1 if anything was lost
or crashed.

  python bench/soak.py --seconds 60      # what make test runs
  python bench/soak.py --seconds 600     # the README's 10-minute run
"""

import argparse
import collections
import math
import os
import random
import threading
import time

os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')

import can  # noqa: E402
import canopen  # noqa: E402
from crossstrip_ros.kinematics import CrossStripModel  # noqa: E402
from crossstrip_ros.testbed import Testbed  # noqa: E402
from diagnostic_msgs.msg import DiagnosticStatus  # noqa: E402
from geometry_msgs.msg import PointStamped  # noqa: E402
import rclpy  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402
from rclpy.qos import DurabilityPolicy, QoSProfile  # noqa: E402
from std_srvs.srv import Trigger  # noqa: E402

canopen.Network.NOTIFIER_CYCLE = 0.05
TERMINAL = ('succeeded', 'rejected', 'aborted', 'preempted', 'canceled')
MODEL = CrossStripModel()


def resident_mb():
    with open('/proc/self/status') as status:
        for line in status:
            if line.startswith('VmRSS:'):
                return int(line.split()[1]) / 1024.0
    return math.nan


class FrameCounter(can.Listener):
    def __init__(self):
        self.count = 0

    def on_message_received(self, msg):
        self.count += 1


def soak(seconds, seed=1, progress=print):
    rng = random.Random(seed)
    context = rclpy.Context()
    rclpy.init(context=context)
    testbed = Testbed(context=context, parameter_overrides=[
        Parameter('profile_velocity', value=[0.02, 0.02]),
        Parameter('profile_acceleration', value=[0.5, 0.5]),
        Parameter('profile_deceleration', value=[0.5, 0.5])])
    client = rclpy.create_node('soak', context=context)
    statuses = collections.defaultdict(list)
    lock = threading.Lock()

    def on_status(msg):
        with lock:
            statuses[msg.hardware_id].append(msg.message)

    client.create_subscription(DiagnosticStatus, 'goal_status', on_status, QoSProfile(
        depth=1000, durability=DurabilityPolicy.TRANSIENT_LOCAL))
    goals = client.create_publisher(PointStamped, 'tip_goal', 100)
    cancel = client.create_client(Trigger, 'crossstrip_trajectory/cancel')
    executor = SingleThreadedExecutor(context=context)
    for node in testbed.nodes + [client]:
        executor.add_node(node)
    crashes = []
    running = threading.Event()
    running.set()

    def spin():
        while running.is_set():
            try:
                executor.spin_once(timeout_sec=0.05)
            except Exception as error:      # noqa: B902 - counted as a crash and reported
                crashes.append(repr(error))

    thread = threading.Thread(target=spin, daemon=True)
    thread.start()
    bus = can.Bus(interface='virtual', channel=testbed.channel)
    frames = FrameCounter()
    notifier = can.Notifier(bus, [frames], timeout=0.05)
    sent, kinds = [], collections.Counter()
    try:
        deadline = time.monotonic() + 10.0
        while testbed.driver.master.status != 'ready' and time.monotonic() < deadline:
            time.sleep(0.01)
        memory_start, frames_start, start = resident_mb(), frames.count, time.monotonic()
        number = 0
        next_report = start + 10.0
        while time.monotonic() - start < seconds:
            number += 1
            action = rng.random()
            goal = PointStamped()
            goal.header.stamp.sec, goal.header.stamp.nanosec = number, rng.randrange(10 ** 9)
            goal.header.frame_id = 'crossstrip_base'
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
            goal_id = f'{goal.header.stamp.sec}.{goal.header.stamp.nanosec:09d}'
            sent.append(goal_id)
            kinds[kind] += 1
            goals.publish(goal)
            if kind.startswith('reachable,'):
                time.sleep(rng.uniform(0.05, 0.6))
                if rng.random() < 0.5:
                    cancel.call_async(Trigger.Request())
                continue                           # the next goal preempts it
            wait_until = time.monotonic() + 20.0
            while time.monotonic() < wait_until:
                with lock:
                    if any(s in TERMINAL for s in statuses[goal_id]):
                        break
                time.sleep(0.005)
            if time.monotonic() > next_report:
                next_report += 10.0
                progress(f'  {time.monotonic() - start:5.0f} s: {len(sent)} goals sent')
        elapsed = time.monotonic() - start
        # Every goal must come to exactly one end.
        grace = time.monotonic() + 20.0
        while time.monotonic() < grace:
            with lock:
                if all(any(s in TERMINAL for s in statuses[g]) for g in sent):
                    break
            time.sleep(0.05)
        memory_end, frame_rate = resident_mb(), (frames.count - frames_start) / elapsed
    finally:
        running.clear()
        thread.join(5.0)
        notifier.stop()
        bus.shutdown()
        testbed.close()
        executor.shutdown()
        for node in testbed.nodes + [client]:
            node.destroy_node()
        rclpy.try_shutdown(context=context)
    with lock:
        ends = {g: [s for s in statuses[g] if s in TERMINAL] for g in sent}
    by_state = collections.Counter(end[0] for end in ends.values() if end)
    lost = [g for g, end in ends.items() if not end]
    doubled = [g for g, end in ends.items() if len(end) > 1]
    return {'seconds': elapsed, 'sent': len(sent), 'kinds': dict(kinds),
            'terminal': dict(by_state), 'lost': lost, 'doubled': doubled, 'crashes': crashes,
            'memory_start': memory_start, 'memory_end': memory_end, 'frame_rate': frame_rate}


def main():
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('--seconds', type=float, default=60.0)
    parser.add_argument('--seed', type=int, default=1)
    args = parser.parse_args()
    print(f'soak: {args.seconds:.0f} s of random goals on the testbed (seed {args.seed})')
    result = soak(args.seconds, args.seed)
    print(f'goals sent: {result["sent"]} in {result["seconds"]:.0f} s '
          f'({", ".join(f"{n} {k}" for k, n in sorted(result["kinds"].items()))})')
    print('terminal states: ' + ', '.join(f'{state} {n}' for state, n in
                                          sorted(result['terminal'].items())))
    print(f'lost goals: {len(result["lost"])}; goals with more than one end: '
          f'{len(result["doubled"])}; crashes: {len(result["crashes"])}')
    print(f'resident memory: {result["memory_start"]:.1f} MB at start, '
          f'{result["memory_end"]:.1f} MB at the end')
    print(f'CAN frames: {result["frame_rate"]:.0f} per second')
    for crash in result['crashes'][:5]:
        print(f'crash: {crash}')
    failed = result['lost'] or result['doubled'] or result['crashes']
    print('soak: FAILED' if failed else 'soak: passed')
    return 1 if failed else 0


if __name__ == '__main__':
    raise SystemExit(main())
