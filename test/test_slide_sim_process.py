"""slide_sim as a separate process on a loopback python-can-remote hub, like real hardware."""

import os
import signal
import socket
import subprocess
import sys
import time

import can
from crossstrip_ros.driver import AxisConfig, MasterConfig, SlideMaster
from crossstrip_ros.slide_sim import DEFAULT_EDS
from helpers import Recorder, wait_until
import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def free_port():
    with socket.socket() as probe:
        probe.bind(('127.0.0.1', 0))
        return probe.getsockname()[1]


def listening(port):
    with socket.socket() as probe:
        return probe.connect_ex(('127.0.0.1', port)) == 0


@pytest.fixture
def hub():
    """Start a python-can-remote hub on loopback; yield its URL."""
    port = free_port()
    process = subprocess.Popen([sys.executable, '-m', 'can_remote', '-i', 'virtual', '-c',
                                f'hub-{port}', '-H', '127.0.0.1', '-p', str(port)],
                               stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        assert wait_until(lambda: listening(port), 10.0), 'the hub did not start'
        yield f'ws://127.0.0.1:{port}/'
    finally:
        process.terminate()
        process.wait(10)


@pytest.fixture
def slide_sim(hub):
    env = dict(os.environ, PYTHONPATH=ROOT)
    process = subprocess.Popen([sys.executable, '-m', 'crossstrip_ros.slide_sim.main',
                                '--interface', 'remote', '--channel', hub,
                                '--positions', '100', '-200'],
                               env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    yield process
    if process.poll() is None:
        process.kill()
        process.wait(10)


def test_master_drives_a_slide_sim_process(hub, slide_sim):
    axes = (AxisConfig('q1', 1, DEFAULT_EDS, limits=(-0.004, 0.004), velocity=0.02,
                       acceleration=0.5, deceleration=0.5),
            AxisConfig('q2', 2, DEFAULT_EDS, offset=0.035, limits=(0.02, 0.05), velocity=0.02,
                       acceleration=0.5, deceleration=0.5))
    bus = can.Bus(interface='remote', channel=hub)
    master = SlideMaster(MasterConfig(axes=axes, boot_timeout=1.0, boot_retries=5), bus=bus)
    try:
        master.start()
        assert wait_until(lambda: master.status == 'ready', 15.0, master.step), \
            master.describe()
        assert master.move({'q1': 0.003, 'q2': 0.045}) == (True, '')
        assert wait_until(lambda: [round(axis.feedback()[1], 9) for axis in master.axes]
                          == [0.003, 0.045], 5.0, master.step)
        master.shutdown()
    finally:
        bus.shutdown()
    slide_sim.send_signal(signal.SIGTERM)
    assert slide_sim.wait(10) == 0
    assert 'drives [1, 2] on remote' in slide_sim.stderr.read()


@pytest.mark.parametrize('signum', [signal.SIGTERM, signal.SIGINT])
def test_sigterm_stops_and_disables_the_drives_visibly_on_the_bus(hub, slide_sim, signum):
    recorder_bus = can.Bus(interface='remote', channel=hub)
    recorder = Recorder()
    notifier = can.Notifier(recorder_bus, [recorder], timeout=0.05)
    env = dict(os.environ, PYTHONPATH=ROOT)
    driver = subprocess.Popen([sys.executable, '-m', 'crossstrip_ros.nodes.driver_node',
                               '--ros-args', '-p', 'can_interface:=remote', '-p',
                               f'can_channel:={hub}', '-p', 'boot_timeout:=1.0'],
                              env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                              text=True)
    try:
        # Ready once both drives were switched back to profile position after homing.
        def homed():
            writes = [d for _, i, d in recorder.snapshot() if i in (0x601, 0x602)
                      and d[:4] == bytes([0x2F, 0x60, 0x60, 0x00]) and d[4] == 1]
            return len(writes) >= 4
        assert wait_until(homed, 20.0), driver.stderr.read() if driver.poll() else 'not homed'
        mark = time.monotonic()
        driver.send_signal(signum)
        assert driver.wait(20) == 0
        after = [(i, d) for t, i, d in recorder.snapshot() if t >= mark]
        for node in (1, 2):
            # A quick stop, then disable voltage last (the end of homing may still precede).
            controlwords = [d[:2] for i, d in after if i == 0x200 + node]
            assert b'\x02\x00' in controlwords and controlwords[-1] == b'\x00\x00'
            assert (0x000, bytes([0x80, node])) in after
        # Stopped cleanly, the drives are not faulted: a new driver simply starts them again.
        restarted = time.monotonic()
        driver = _start_driver(hub)
        assert wait_until(lambda: _operation_enabled(recorder, 1, restarted)
                          and _operation_enabled(recorder, 2, restarted), 20.0)
    finally:
        if driver.poll() is None:
            driver.kill()
            driver.wait(10)
        notifier.stop()
        recorder_bus.shutdown()


def _start_driver(hub, *extra):
    env = dict(os.environ, PYTHONPATH=ROOT)
    return subprocess.Popen([sys.executable, '-m', 'crossstrip_ros.nodes.driver_node',
                             '--ros-args', '-p', 'can_interface:=remote', '-p',
                             f'can_channel:={hub}', '-p', 'boot_timeout:=1.0', *extra],
                            env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                            text=True)


def _operation_enabled(recorder, node, since):
    frames = [d for t, i, d in recorder.snapshot() if i == 0x180 + node and t >= since]
    return bool(frames) and frames[-1][0] & 0x6F == 0x27


def test_sigkill_faults_the_drives_and_a_restarted_driver_recovers(hub, slide_sim):
    import rclpy
    from sensor_msgs.msg import JointState
    recorder_bus = can.Bus(interface='remote', channel=hub)
    recorder = Recorder()
    notifier = can.Notifier(recorder_bus, [recorder], timeout=0.05)
    context = rclpy.Context()
    rclpy.init(context=context)
    client = rclpy.create_node('sigkill_client', context=context)
    command = client.create_publisher(JointState, 'joint_command', 10)
    driver = _start_driver(hub, '-p', 'consumer_timeout:=0.2', '-p',
                           'profile_velocity:=[0.002, 0.002]')
    try:
        start = time.monotonic()
        assert wait_until(lambda: _operation_enabled(recorder, 1, start)
                          and _operation_enabled(recorder, 2, start)
                          and len([1 for _, i, d in recorder.snapshot()
                                   if i in (0x601, 0x602) and d[:5] == bytes(
                                       [0x2F, 0x60, 0x60, 0x00, 0x01])]) >= 4, 20.0)
        assert wait_until(lambda: command.get_subscription_count() > 0, 10.0)
        # A slow 4 mm move, sent until the driver (ready once homing ends) takes it.
        assert wait_until(lambda: any(i == 0x201 and d[0] == 0x3F
                                      for _, i, d in recorder.snapshot()), 5.0,
                          lambda: command.publish(JointState(name=['q1'], position=[0.004])),
                          interval=0.2)
        time.sleep(0.3)
        killed = time.monotonic()
        driver.send_signal(signal.SIGKILL)
        driver.wait(10)

        def heartbeat_faults():
            return {i for t, i, d in recorder.snapshot()
                    if t >= killed and i in (0x81, 0x82) and d[:2] == b'\x30\x81'}

        assert wait_until(lambda: heartbeat_faults() == {0x81, 0x82}, 2.0)
        first = min(t for t, i, d in recorder.snapshot()
                    if t >= killed and i in (0x81, 0x82) and d[:2] == b'\x30\x81')
        assert first - killed < 0.2 + 0.1                  # the consumer time, plus a beat
        # Stopped: q1's reported position no longer changes (its TPDOs keep coming).
        time.sleep(0.5)
        positions = [int.from_bytes(d[2:6], 'little', signed=True)
                     for t, i, d in recorder.snapshot() if i == 0x181 and t >= time.monotonic()
                     - 0.3]
        assert positions and len(set(positions)) == 1 and 0 < positions[0] < 4000
        # A new driver boots and configures the drives, finds them faulted and says so; a
        # recover resets the faults and enables them again.
        restarted = time.monotonic()
        driver = _start_driver(hub)
        from rclpy.executors import SingleThreadedExecutor
        from std_srvs.srv import Trigger
        from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(client)
        errors = []
        client.create_subscription(DiagnosticArray, 'diagnostics', lambda msg: errors.extend(
            s for s in msg.status if s.level == DiagnosticStatus.ERROR), 10)
        recover = client.create_client(Trigger, 'crossstrip_driver/recover')
        assert recover.wait_for_service(timeout_sec=20.0)
        # As a user would: the new driver reports the faulted drives, then recover.
        assert wait_until(lambda: errors, 20.0, lambda: executor.spin_once(timeout_sec=0.05),
                          interval=0.0)
        assert 'fault' in errors[0].message
        assert not _operation_enabled(recorder, 1, restarted)      # faulted until recover
        # The killed driver's service may still be known to discovery for a while, and a
        # request sent before the new server matched is lost: call until one is answered.
        deadline = time.monotonic() + 30.0
        answered = None
        while answered is None and time.monotonic() < deadline:
            future = recover.call_async(Trigger.Request())
            executor.spin_until_future_complete(future, timeout_sec=2.0)
            answered = future.result()
        assert answered is not None and answered.success
        assert wait_until(lambda: _operation_enabled(recorder, 1, restarted)
                          and _operation_enabled(recorder, 2, restarted), 20.0)
        executor.shutdown()
    finally:
        if driver.poll() is None:
            driver.terminate()
            driver.wait(20)
        client.destroy_node()
        rclpy.try_shutdown(context=context)
        notifier.stop()
        recorder_bus.shutdown()
