"""
Benchmarks of the CAN driver: prints figures with their targets.

- joint_command -> RPDO frame latency (median, p99): a client node publishes set-points, a bus
  recorder timestamps the RPDO frames (in-process virtual bus, simulated drives);
- SDO round trip (median, p99): uploads of 0x1000 through the master's SDO worker;
- the highest state_rate the node sustains with < 1 % missed joint_states;
- the idle driver's CPU: the driver process at 100 Hz with the drives in a separate slide_sim
  process on a loopback python-can-remote hub (so the figure is the driver's own).

Run: make bench (or python bench/bench_driver.py [--quick],
after source install/setup.bash)
"""

import argparse
import os
import threading
import time
import uuid

os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')

import _source_tree  # noqa: E402, F401 - the package and test/ on sys.path
import can  # noqa: E402
from crossstrip_ros.driver.state import DriverState  # noqa: E402
from crossstrip_ros.nodes import qos  # noqa: E402
from crossstrip_testing import Rig  # noqa: E402
from crossstrip_testing.processes import driver_on_hub, Hub, idle_cpu, start_slide_sim, \
    stop  # noqa: E402
from crossstrip_testing.verdicts import (add_quick_option, detail, quiet_logs,  # noqa: E402
                                         report)
import numpy as np  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402


class Stack:
    """The driver node on simulated drives (a Rig), spinning in a background thread."""

    def __init__(self, state_rate=100.0):
        self.rig = Rig(f'bench-{uuid.uuid4().hex[:8]}', 'driver',
                       parameters={'state_rate': state_rate}, fast_supervision=False)
        self.node, self.states = self.rig.node, 0
        self.rig.client.node.create_subscription(JointState, 'joint_states', self._count,
                                                 qos.JOINT_STATES)
        self.command = self.rig.client.joint_command
        self._thread = threading.Thread(target=self.rig.executor.spin, daemon=True)
        self._thread.start()

    def _count(self, msg):
        self.states += 1

    def wait_ready(self, timeout=20.0):
        # The lifecycle driver has a master only from its configure on.
        deadline = time.monotonic() + timeout
        while not ready(self.node.master) and time.monotonic() < deadline:
            time.sleep(0.01)                # pace: of the probe
        if not ready(self.node.master):
            master = self.node.master
            raise RuntimeError(master.reason if master else 'the driver never configured')

    def close(self):
        self.rig.executor.shutdown()
        self._thread.join(5.0)
        self.rig.close()


def ready(master):
    """Return True once the driver's master exists and is ready for motion."""
    return master is not None and master.state is DriverState.READY


def percentiles(samples):
    samples = np.asarray(samples)
    return np.median(samples), np.percentile(samples, 99)


def bench_latency_and_sdo(samples=200):
    stack = Stack()
    recorder_bus = can.Bus(interface='virtual', channel=stack.rig.channel)
    try:
        stack.wait_ready()
        latencies = []
        for i in range(samples):
            target = 0.001 if i % 2 else -0.001
            counts = round(target * 1e6)
            sent = time.time()
            stack.command.publish(JointState(name=['q1'], position=[target]))
            deadline = sent + 1.0
            while time.time() < deadline:
                msg = recorder_bus.recv(timeout=0.1)
                if msg is not None and msg.arbitration_id == 0x201 and \
                        int.from_bytes(msg.data[2:6], 'little', signed=True) == counts and \
                        msg.data[0] == 0x3F:
                    latencies.append(msg.timestamp - sent)
                    break
            time.sleep(0.03)        # pace: the handshake finishes before the next set-point
        axis = stack.node.master.axes[0]
        round_trips = []
        for _ in range(samples):
            start = time.perf_counter()
            axis.read_object(0x1000).result()
            round_trips.append(time.perf_counter() - start)
    finally:
        recorder_bus.shutdown()
        stack.close()
    return latencies, round_trips


def bench_state_rate(rates=(100.0, 200.0, 500.0, 1000.0), seconds=2.0):
    results = []
    for rate in rates:
        stack = Stack(state_rate=rate)
        try:
            stack.wait_ready()
            time.sleep(0.2)                 # window: what was on the way has come
            before, start = stack.states, time.monotonic()
            time.sleep(seconds)             # duration: the measurement's
            received = stack.states - before
            elapsed = time.monotonic() - start
        finally:
            stack.close()
        results.append((rate, received / elapsed, 1.0 - received / (rate * elapsed)))
    return results


def bench_cpu(seconds=5.0):
    """Return the idle driver process's CPU (cores), the drives in slide_sim, at 100 Hz."""
    with Hub() as hub:
        sim = start_slide_sim(hub.url, stderr=None)
        driver = driver_on_hub(hub.url, stderr=None)
        try:
            return idle_cpu(driver, seconds, settle=1.0)
        finally:
            stop(driver)
            stop(sim)


def main():
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    add_quick_option(parser)
    quick = parser.parse_args().quick
    quiet_logs()
    latencies, round_trips = bench_latency_and_sdo(20 if quick else 200)
    median, p99 = percentiles(latencies)
    report(f'joint_command -> RPDO latency: median {median * 1e3:.3f} ms, p99 {p99 * 1e3:.3f} '
           f'ms ({len(latencies)} set-points)', 'median <= 1 ms', median <= 1e-3)
    median, p99 = percentiles(round_trips)
    report(f'SDO round trip (upload 0x1000 via the SDO worker): median {median * 1e3:.3f} ms, '
           f'p99 {p99 * 1e3:.3f} ms', 'median <= 1 ms', median <= 1e-3)
    sustained, rows = 0.0, []
    rates = (100.0, 500.0) if quick else (100.0, 200.0, 500.0, 1000.0)
    for rate, achieved, missed in bench_state_rate(rates, 0.5 if quick else 2.0):
        rows.append(f'state_rate {rate:6.0f} Hz: {achieved:7.1f} joint_states/s received, '
                    f'{100.0 * max(missed, 0.0):5.2f} % missed')
        if missed < 0.01:
            sustained = max(sustained, rate)
    report(f'highest state_rate sustained with < 1 % missed: {sustained:.0f} Hz', '>= 500 Hz',
           sustained >= 500.0)
    for row in rows:
        detail(row)
    cpu = bench_cpu(2.0 if quick else 5.0)
    report(f'idle driver process at 100 Hz (drives in another process): {cpu:.3f} of a core '
           f'({50.0 * cpu:.1f} % per axis)', '< 0.1 core', cpu < 0.1)


if __name__ == '__main__':
    main()
