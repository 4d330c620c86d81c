"""
Benchmarks of the CAN driver: prints figures, asserts nothing.

- joint_command -> RPDO frame latency (median, p99): a client node publishes set-points, a bus
  recorder timestamps the RPDO frames (in-process virtual bus, simulated drives);
- SDO round trip (median, p99): uploads of 0x1000 through the master's SDO worker;
- the highest state_rate the node sustains with < 1 % missed joint_states;
- CPU per axis: the driver process at 100 Hz with the drives in a separate slide_sim process on
  a loopback python-can-remote hub (so the figure is the driver's own).

Run: make bench
"""

import os
import socket
import subprocess
import sys
import threading
import time

os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')

import can  # noqa: E402
import canopen  # noqa: E402
from crossstrip_ros.nodes.driver_node import DriverNode  # noqa: E402
from crossstrip_ros.slide_sim import DriveHost, SimulatedDrive  # noqa: E402
import numpy as np  # noqa: E402
import rclpy  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402

canopen.Network.NOTIFIER_CYCLE = 0.05
ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


class Stack:
    """Driver node (and, unless remote, simulated drives) spinning in a background thread."""

    def __init__(self, channel, interface='virtual', state_rate=100.0, simulate=True):
        self.sim_bus = self.host = None
        if simulate:
            self.sim_bus = can.Bus(interface=interface, channel=channel)
            now = time.monotonic()
            self.host = DriveHost(self.sim_bus, [SimulatedDrive(1, now=now),
                                                 SimulatedDrive(2, now=now)]).start()
        self.context = rclpy.Context()
        rclpy.init(context=self.context)
        self.bus = can.Bus(interface=interface, channel=channel)
        self.node = DriverNode(bus=self.bus, context=self.context, parameter_overrides=[
            Parameter('can_channel', value=channel), Parameter('state_rate', value=state_rate),
            Parameter('boot_timeout', value=2.0)])
        self.client = rclpy.create_node('bench_client', context=self.context)
        self.states = 0
        self.client.create_subscription(JointState, 'joint_states', self._count, 100)
        self.command = self.client.create_publisher(JointState, 'joint_command', 10)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.executor.add_node(self.client)
        self._thread = threading.Thread(target=self.executor.spin, daemon=True)
        self._thread.start()

    def _count(self, msg):
        self.states += 1

    def wait_ready(self, timeout=20.0):
        deadline = time.monotonic() + timeout
        while self.node.master.status != 'ready' and time.monotonic() < deadline:
            time.sleep(0.01)
        if self.node.master.status != 'ready':
            raise RuntimeError(self.node.master.describe())

    def close(self):
        self.executor.shutdown()
        self.node.close()
        self.node.destroy_node()
        self.client.destroy_node()
        rclpy.try_shutdown(context=self.context)
        self.bus.shutdown()
        if self.host is not None:
            self.host.stop()
            self.sim_bus.shutdown()


def percentiles(samples):
    samples = np.asarray(samples)
    return np.median(samples), np.percentile(samples, 99)


def bench_latency_and_sdo(samples=200):
    channel = f'bench-{os.getpid()}-latency'
    stack = Stack(channel)
    recorder_bus = can.Bus(interface='virtual', channel=channel)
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
            time.sleep(0.03)        # let the handshake finish before the next set-point
        sdo = stack.node.master.axes[0].node.sdo
        round_trips = []
        for _ in range(samples):
            start = time.perf_counter()
            stack.node.master.axes[0]._worker.submit(sdo.upload, 0x1000, 0).result()
            round_trips.append(time.perf_counter() - start)
    finally:
        recorder_bus.shutdown()
        stack.close()
    return latencies, round_trips


def bench_state_rate(rates=(100.0, 200.0, 500.0, 1000.0), seconds=2.0):
    results = []
    for rate in rates:
        stack = Stack(f'bench-{os.getpid()}-rate-{int(rate)}', state_rate=rate)
        try:
            stack.wait_ready()
            time.sleep(0.2)
            before, start = stack.states, time.monotonic()
            time.sleep(seconds)
            received = stack.states - before
            elapsed = time.monotonic() - start
        finally:
            stack.close()
        results.append((rate, received / elapsed, 1.0 - received / (rate * elapsed)))
    return results


def bench_cpu(seconds=5.0):
    with socket.socket() as probe:
        probe.bind(('127.0.0.1', 0))
        port = probe.getsockname()[1]
    url = f'ws://127.0.0.1:{port}/'
    env = dict(os.environ, PYTHONPATH=ROOT)
    hub = subprocess.Popen([sys.executable, '-m', 'can_remote', '-i', 'virtual', '-c',
                            f'hub-{port}', '-H', '127.0.0.1', '-p', str(port)],
                           stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    sim = None
    try:
        deadline = time.monotonic() + 10.0
        while time.monotonic() < deadline:
            with socket.socket() as probe:
                if probe.connect_ex(('127.0.0.1', port)) == 0:
                    break
            time.sleep(0.05)
        sim = subprocess.Popen([sys.executable, '-m', 'crossstrip_ros.slide_sim.main',
                                '--interface', 'remote', '--channel', url], env=env,
                               stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        stack = Stack(url, interface='remote', simulate=False)
        try:
            stack.wait_ready()
            cpu, wall = time.process_time(), time.monotonic()
            time.sleep(seconds)
            cpu, wall = time.process_time() - cpu, time.monotonic() - wall
        finally:
            stack.close()
    finally:
        for process in (sim, hub):
            if process is not None:
                process.terminate()
                process.wait(10)
    return 100.0 * cpu / wall / 2.0


def main():
    latencies, round_trips = bench_latency_and_sdo()
    median, p99 = percentiles(latencies)
    print(f'joint_command -> RPDO latency: median {median * 1e3:.3f} ms, p99 {p99 * 1e3:.3f} ms '
          f'({len(latencies)} set-points)')
    median, p99 = percentiles(round_trips)
    print(f'SDO round trip (upload 0x1000 via the SDO worker): median {median * 1e3:.3f} ms, '
          f'p99 {p99 * 1e3:.3f} ms')
    sustained = 0.0
    for rate, achieved, missed in bench_state_rate():
        print(f'state_rate {rate:6.0f} Hz: {achieved:7.1f} joint_states/s received, '
              f'{100.0 * max(missed, 0.0):5.2f} % missed')
        if missed < 0.01:
            sustained = max(sustained, rate)
    print(f'highest state_rate sustained with < 1 % missed: {sustained:.0f} Hz')
    print(f'driver CPU per axis at 100 Hz (drives in another process): {bench_cpu():.1f} % '
          f'of one core')


if __name__ == '__main__':
    main()
