"""
Benchmarks of the whole system on the testbed: prints figures with their targets.

- goal motion time / ideal motion time: tip goals (with the 5-cycle dither), from the goal
  sent to its status saying it measures (its motion done; the tracker's average after it is
  printed apart), against the time the same moves take with no waiting in between: the
  straight tip path as the trajectory node plans it (``plan_straight``'s duration; the joint
  move's trapezoids where the line is refused and the node falls back), then the dither's
  steps on the trapezoidal profile at the configured velocity and acceleration;
- joint_states -> backbone latency (median, p99): backbone reception time minus the stamp of
  the joint state it was computed from, in the testbed and for the node on its own executor
  (as when it runs as its own process);
- the highest backbone rate the kinematics node sustains: joint states published at rising
  rates, backbones counted;
- the idle testbed's CPU (its process, homed, nothing moving, the tracker on), beside the same
  testbed on rclpy's SingleThreadedExecutor (``CROSSSTRIP_ROS_EXECUTOR=single``) as the
  baseline in the same run.

Run: make bench (or python bench/bench_system.py [--quick],
after source install/setup.bash)
"""

import argparse
from contextlib import ExitStack
import os
import subprocess
import time

os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')

import _source_tree  # noqa: E402, F401 - the package and test/ on sys.path
from crossstrip_ros.clients import spinning  # noqa: E402
from crossstrip_ros.demo.testbed import Testbed  # noqa: E402
from crossstrip_ros.driver.state import DriverState  # noqa: E402
from crossstrip_ros.kinematics import CrossStripModel  # noqa: E402
from crossstrip_ros.nodes.kinematics_node import KinematicsNode  # noqa: E402
from crossstrip_ros.slide_sim.motion import trapezoid_time  # noqa: E402
from crossstrip_ros.trajectory.dither import plan_dither  # noqa: E402
from crossstrip_ros.trajectory.tip_path import plan_straight  # noqa: E402
from crossstrip_testing.processes import idle_cpu, start_node, stop  # noqa: E402
from crossstrip_testing.verdicts import (add_quick_option, detail, quiet_logs,  # noqa: E402
                                         report)
from diagnostic_msgs.msg import DiagnosticStatus  # noqa: E402
from geometry_msgs.msg import PointStamped  # noqa: E402
from nav_msgs.msg import Path  # noqa: E402
import numpy as np  # noqa: E402
import rclpy  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402
from rclpy.qos import DurabilityPolicy, QoSProfile  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402

VELOCITY, ACCELERATION = 0.01, 0.1      # the driver's defaults, m/s and m/s^2
LIMITS = ((-0.004, 0.004), (0.02, 0.05))    # the joints' default limits, m
MODEL = CrossStripModel()


def ideal_time(start, set_points):
    """Return the time the moves between set-points take, both axes at once, no waiting."""
    total, here = 0.0, start
    for point in set_points:
        total += max(trapezoid_time(b - a, VELOCITY, ACCELERATION, ACCELERATION)
                     for a, b in zip(here, point))
        here = point
    return total


def ideal_goal_time(start, solution, dither):
    """Return a goal's ideal time: its straight path as planned (or the joint move), the dither."""
    path = plan_straight(MODEL, start, MODEL.tip(*solution), LIMITS[0], LIMITS[1],
                         (VELOCITY, VELOCITY), (ACCELERATION, ACCELERATION))
    approach = path.duration if not path.reason else ideal_time(start, [solution])
    return approach + ideal_time(solution, dither)


def bench_goals(goals=8, seed=2015):
    context = rclpy.Context()
    rclpy.init(context=context)
    testbed = Testbed(context=context, parameter_overrides=[Parameter('state_rate', value=200.0)])
    client = rclpy.create_node('bench_goals', context=context)
    statuses, backbones = [], []
    latched = QoSProfile(depth=1000, durability=DurabilityPolicy.TRANSIENT_LOCAL)
    client.create_subscription(DiagnosticStatus, 'goal_status',
                               lambda msg: statuses.append((time.monotonic(), msg)), latched)

    def on_backbone(msg):
        stamp = msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9
        backbones.append(client.get_clock().now().nanoseconds * 1e-9 - stamp)

    client.create_subscription(Path, 'backbone', on_backbone, QoSProfile(depth=1000))
    publisher = client.create_publisher(PointStamped, 'tip_goal', 10)
    executor = SingleThreadedExecutor(context=context)
    for node in testbed.nodes + [client]:
        executor.add_node(node)
    spin = ExitStack()
    spin.enter_context(spinning(executor))
    rng = np.random.default_rng(seed)
    ratios, actual_total, ideal_total, averaging = [], 0.0, 0.0, []
    try:
        deadline = time.monotonic() + 10.0
        # The lifecycle driver has a master only from its configure on.
        while (testbed.driver.master is None
               or testbed.driver.master.state is not DriverState.READY) \
                and time.monotonic() < deadline:
            time.sleep(0.01)                # pace: of the probe
        for number in range(1, goals + 1):
            q1, q2 = rng.uniform(-0.003, 0.003), rng.uniform(0.022, 0.048)
            x, z = MODEL.tip(q1, q2)
            start = tuple(f.position for f in testbed.driver.master.feedback())
            result = MODEL.inverse(x, z, current=start)
            dither = [tuple(p) for p in plan_dither(result.q1, result.q2)]
            goal = PointStamped()
            goal.header.stamp.sec, goal.header.frame_id = number, 'crossstrip_base'
            goal.point.x, goal.point.z = float(x), float(z)
            sent = time.monotonic()
            publisher.publish(goal)
            goal_id = f'{number}.000000000'
            while time.monotonic() - sent < 60.0 and not any(
                    s.hardware_id == goal_id and s.message == 'succeeded' for _, s in statuses):
                time.sleep(0.001)           # pace: of the probe
            measuring, succeeded = phase_times(statuses, goal_id)
            actual = measuring - sent
            averaging.append(succeeded - measuring)
            ideal = ideal_goal_time(start, (result.q1, result.q2), dither)
            ratios.append(actual / ideal)
            actual_total += actual
            ideal_total += ideal
    finally:
        spin.close()
        executor.shutdown()
        testbed.close()
        for node in testbed.nodes + [client]:
            node.destroy_node()
        rclpy.try_shutdown(context=context)
    return ratios, actual_total, ideal_total, backbones, averaging


def phase_times(statuses, goal_id):
    """Return when a goal's status said it was measuring (its motion done), and succeeded."""
    mine = [(when, s) for when, s in statuses if s.hardware_id == goal_id]
    succeeded = next(when for when, s in mine if s.message == 'succeeded')
    measuring = next((when for when, s in mine
                      if any(v.key == 'phase' and v.value == 'measuring' for v in s.values)),
                     succeeded)             # no tracker: success is the motion's end
    return measuring, succeeded


def spin_apart(context, *nodes):
    """Spin each node on its own executor and thread; return a function that stops them."""
    stack = ExitStack()
    executors = []
    for node in nodes:
        executors.append(SingleThreadedExecutor(context=context))
        executors[-1].add_node(node)
        stack.enter_context(spinning(executors[-1]))

    def stop():
        # Threads first, then the executors: shutting an executor down while it spins races
        # its guard condition's destruction (InvalidHandle in the spinning thread).
        stack.close()
        for executor in executors:
            executor.shutdown()
    return stop


def bench_node_latency(rate=100.0, seconds=3.0):
    """Return joint_states -> backbone latencies of a kinematics node spinning on its own."""
    context = rclpy.Context()
    rclpy.init(context=context)
    node = KinematicsNode(context=context)
    client = rclpy.create_node('bench_latency', context=context)
    latencies = []

    def on_backbone(msg):
        stamp = msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9
        latencies.append(client.get_clock().now().nanoseconds * 1e-9 - stamp)

    client.create_subscription(Path, 'backbone', on_backbone, QoSProfile(depth=1000))
    publisher = client.create_publisher(JointState, 'joint_states', QoSProfile(depth=10))

    sent = [0]

    def publish():
        # Joints that move (a micrometre back and forth): ones that stand still are published
        # once a second only.
        sent[0] += 1
        msg = JointState(name=['q1', 'q2'], position=[0.002 + 1e-6 * (sent[0] % 2), 0.03])
        msg.header.stamp = client.get_clock().now().to_msg()
        publisher.publish(msg)

    client.create_timer(1.0 / rate, publish)
    stop = spin_apart(context, node, client)
    time.sleep(seconds)                     # duration: the measurement's
    stop()
    node.destroy_node()
    client.destroy_node()
    rclpy.try_shutdown(context=context)
    return latencies[10:]


def bench_backbone_rate(rates=(100, 500, 1000, 2000), seconds=2.0):
    results = []
    for rate in rates:
        context = rclpy.Context()
        rclpy.init(context=context)
        node = KinematicsNode(context=context,
                              parameter_overrides=[Parameter('max_rate', value=1e5)])
        client = rclpy.create_node('bench_rate', context=context)
        count = [0]
        client.create_subscription(Path, 'backbone', lambda msg: count.__setitem__(
            0, count[0] + 1), QoSProfile(depth=1000))
        publisher = client.create_publisher(JointState, 'joint_states', QoSProfile(depth=1000))
        step = [0]

        def publish():
            step[0] += 1
            msg = JointState(name=['q1', 'q2'], position=[0.002 * np.sin(step[0] * 1e-3), 0.03])
            msg.header.stamp = client.get_clock().now().to_msg()
            publisher.publish(msg)

        client.create_timer(1.0 / rate, publish)
        stop = spin_apart(context, node, client)
        time.sleep(0.5)                     # window: what was on the way has come
        before, sent_before, start = count[0], step[0], time.monotonic()
        time.sleep(seconds)                 # duration: the measurement's
        received, sent = count[0] - before, step[0] - sent_before
        elapsed = time.monotonic() - start
        stop()
        node.destroy_node()
        client.destroy_node()
        rclpy.try_shutdown(context=context)
        results.append((rate, sent / elapsed, received / elapsed))
    return results


def bench_idle_testbed(executor, seconds=5.0):
    """Return the CPU (cores) of the idle testbed process on ``executor`` (events or single)."""
    testbed = start_node('testbed', stderr=subprocess.DEVNULL,
                         env={'CROSSSTRIP_ROS_EXECUTOR': executor})
    try:
        return idle_cpu(testbed, seconds)
    finally:
        stop(testbed)


def main():
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    add_quick_option(parser)
    quick = parser.parse_args().quick
    quiet_logs()
    ratios, actual, ideal, latencies, averaging = bench_goals(2 if quick else 8)
    report(f'goal motion (sent to measuring) / ideal motion time: {actual / ideal:.3f} overall '
           f'({actual:.1f} s for {ideal:.1f} s of moves; per goal '
           f'{min(ratios):.3f} ... {max(ratios):.3f}), {len(ratios)} goals: straight path as '
           'planned, then the dither',
           '<= 1.10', actual / ideal <= 1.10)
    detail(f"then the tracker's average (closed_loop_samples at its 60 Hz): "
           f'{np.mean(averaging):.3f} s a goal')
    median, p99 = np.median(latencies), np.percentile(latencies, 99)
    report(f'joint_states -> backbone latency in the testbed (one executor for all three '
           f'nodes): median {median * 1e3:.3f} ms, p99 {p99 * 1e3:.3f} ms', 'median <= 5 ms',
           median <= 5e-3)
    alone = bench_node_latency(seconds=1.0 if quick else 3.0)
    median, p99 = np.median(alone), np.percentile(alone, 99)
    report(f'joint_states -> backbone latency, kinematics node on its own executor: median '
           f'{median * 1e3:.3f} ms, p99 {p99 * 1e3:.3f} ms ({len(alone)} at 100 Hz)',
           'median <= 2 ms', median <= 2e-3)
    sustained, rows = 0, []
    rates = (100, 500) if quick else (100, 500, 1000, 2000)
    for rate, sent, received in bench_backbone_rate(rates, 0.5 if quick else 2.0):
        rows.append(f'joint_states at {rate:5d} Hz (sent {sent:7.1f}/s): {received:7.1f} '
                    f'backbones/s ({100.0 * received / sent:.1f} % of those sent)')
        if received >= 0.99 * sent:
            sustained = max(sustained, received)
    # Twice the default joint_states rate (100 Hz): the node keeps up with a faster driver.
    report(f'highest backbone rate sustained (>= 99 % of the joint states sent): '
           f'{sustained:.0f} Hz', '>= 200 Hz', sustained >= 200)
    for row in rows:
        detail(row)
    seconds = 3.0 if quick else 10.0
    events, single = bench_idle_testbed('events', seconds), bench_idle_testbed('single', seconds)
    report(f'idle testbed process (homed, tracker on): {events:.3f} of a core; on the '
           f'SingleThreadedExecutor {single:.3f} (x{single / events:.2f})', '< 0.3 core',
           events < 0.3)


if __name__ == '__main__':
    main()
