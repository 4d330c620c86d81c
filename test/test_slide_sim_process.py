"""slide_sim and the driver as separate processes on a loopback python-can-remote hub."""

import signal
import time

import can
from crossstrip_ros.driver import MasterConfig, SlideMaster
from crossstrip_ros.driver.state import DriverState
from crossstrip_testing import Client, Recorder, slide_axes
from crossstrip_testing.processes import driver_on_hub, start_slide_sim, stop
from diagnostic_msgs.msg import DiagnosticStatus
import pytest
import rclpy
from rclpy.executors import SingleThreadedExecutor
from std_srvs.srv import Trigger

pytestmark = pytest.mark.lab      # the tier (doc/tests-and-benchmarks.md)


@pytest.fixture
def slide_sim(hub):
    process = start_slide_sim(hub.url, '--positions', '100', '-200')
    yield process
    stop(process, signal.SIGKILL)


@pytest.fixture
def recorder(hub):
    bus = can.Bus(interface='remote', channel=hub.url)
    listener = Recorder()
    notifier = can.Notifier(bus, [listener], timeout=0.05)
    yield listener
    notifier.stop()
    bus.shutdown()


def homed_and_ready(recorder, count=4, since=0.0):
    """Both drives switched back to profile position mode after homing (mode 1 written)."""
    writes = [d for t, i, d in recorder.snapshot(since=since) if i in (0x601, 0x602)
              and d[:5] == bytes([0x2F, 0x60, 0x60, 0x00, 0x01])]
    return len(writes) >= count


def operation_enabled(recorder, node, since):
    frames = recorder.data(0x180 + node, since)
    return bool(frames) and frames[-1][0] & 0x6F == 0x27


def test_master_drives_a_slide_sim_process(hub, slide_sim):
    bus = can.Bus(interface='remote', channel=hub.url)
    master = SlideMaster(MasterConfig(axes=slide_axes(), boot_timeout=1.0, boot_retries=5),
                         bus=bus)
    try:
        master.start()
        deadline = time.monotonic() + 15.0
        while master.state is not DriverState.READY and time.monotonic() < deadline:
            master.step()
            time.sleep(0.005)      # pace: the master's cycle (the driver node runs it at 100 Hz)
        assert master.state is DriverState.READY, master.reason
        assert master.move({'q1': 0.003, 'q2': 0.045}) == (True, '')
        deadline = time.monotonic() + 5.0
        while [round(f.position, 9) for f in master.feedback()] != [0.003, 0.045] \
                and time.monotonic() < deadline:
            master.step()
            time.sleep(0.005)      # pace: the master's cycle
        assert [round(f.position, 9) for f in master.feedback()] == [0.003, 0.045]
        master.shutdown()
    finally:
        bus.shutdown()
    assert stop(slide_sim) == 0
    assert 'drives [1, 2] on remote' in slide_sim.stderr.read()


@pytest.mark.parametrize('signum', [signal.SIGTERM, signal.SIGINT])
def test_sigterm_stops_and_disables_the_drives_visibly_on_the_bus(hub, slide_sim, recorder,
                                                                  signum):
    driver = driver_on_hub(hub.url, '-p', 'boot_timeout:=1.0')
    try:
        assert recorder.wait_for(lambda: homed_and_ready(recorder), 30.0), \
            driver.stderr.read() if driver.poll() is not None else 'not homed'
        mark = recorder.snapshot()[-1][0]
        assert stop(driver, signum) == 0
        after = [(i, d) for t, i, d in recorder.snapshot(since=mark)]
        for node in (1, 2):
            # A quick stop, then disable voltage last (the end of homing may still precede).
            controlwords = [d[:2] for i, d in after if i == 0x200 + node]
            assert b'\x02\x00' in controlwords and controlwords[-1] == b'\x00\x00'
            assert (0x000, bytes([0x80, node])) in after
        # Stopped cleanly, the drives are not faulted: a new driver simply starts them again.
        restarted = recorder.snapshot()[-1][0]
        driver = driver_on_hub(hub.url, '-p', 'boot_timeout:=1.0')
        assert recorder.wait_for(lambda: operation_enabled(recorder, 1, restarted)
                                 and operation_enabled(recorder, 2, restarted), 30.0)
    finally:
        stop(driver)


def test_sigkill_faults_the_drives_and_a_restarted_driver_recovers(hub, slide_sim, recorder):
    context = rclpy.Context()
    rclpy.init(context=context)
    client = Client(context, 'sigkill_client')
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(client.node)
    driver = driver_on_hub(hub.url, '-p', 'consumer_timeout:=0.2',
                           '-p', 'profile_velocity:=[0.002, 0.002]')
    try:
        assert recorder.wait_for(lambda: homed_and_ready(recorder), 30.0)
        # A slow 4 mm move, sent until the driver (ready once homing ends) takes it.
        deadline = time.monotonic() + 10.0
        while not any(d[0] == 0x3F for d in recorder.data(0x201)):
            assert time.monotonic() < deadline, 'the move was never sent'
            client.send_joints(['q1'], [0.004])
            executor.spin_once(timeout_sec=0.2)
        assert recorder.wait_frames(0x181, 60, 5.0)            # 0.3 s into the move
        killed = recorder.snapshot()[-1][0]
        assert stop(driver, signal.SIGKILL) == -signal.SIGKILL

        def heartbeat_faults():
            return {i for t, i, d in recorder.snapshot(since=killed)
                    if i in (0x81, 0x82) and d[:2] == b'\x30\x81'}

        assert recorder.wait_for(lambda: heartbeat_faults() == {0x81, 0x82}, 2.0)
        first = min(t for t, i, d in recorder.snapshot(since=killed)
                    if i in (0x81, 0x82) and d[:2] == b'\x30\x81')
        assert first - killed < 0.2 + 0.1                  # the consumer time, plus a beat
        # Stopped: q1's reported position no longer changes (its TPDOs keep coming).
        assert recorder.wait_frames(0x181, 100, 5.0)
        positions = [int.from_bytes(d[2:6], 'little', signed=True)
                     for d in recorder.data(0x181)[-60:]]
        assert len(set(positions)) == 1 and 0 < positions[0] < 4000
        # A new driver boots and configures the drives, finds them faulted and says so; a
        # recover resets the faults and enables them, but the previous driver did not stop
        # cleanly: homing on the current position waits for a deliberate home.
        restarted = recorder.snapshot()[-1][0]
        driver = driver_on_hub(hub.url)
        deadline = time.monotonic() + 30.0
        while not any(s.level == DiagnosticStatus.ERROR for a in client.diagnostics
                      for s in a.status):
            assert time.monotonic() < deadline, 'the new driver reported no fault'
            executor.spin_once(timeout_sec=0.05)
        error = next(s for a in client.diagnostics for s in a.status
                     if s.level == DiagnosticStatus.ERROR)
        assert 'fault' in error.message
        assert not operation_enabled(recorder, 1, restarted)      # faulted until recover
        recover = client.service(Trigger, 'crossstrip_driver/recover')
        # The killed driver's service may still be known to discovery for a while, and a
        # request sent before the new server matched is lost: call until one is answered.
        answered = None
        while answered is None and time.monotonic() < deadline:
            future = recover.call_async(Trigger.Request())
            executor.spin_until_future_complete(future, timeout_sec=10.0)
            answered = future.result()
        assert answered is not None and not answered.success
        assert 'did not stop cleanly' in answered.message
        assert recorder.wait_for(lambda: operation_enabled(recorder, 1, restarted)
                                 and operation_enabled(recorder, 2, restarted), 30.0)
        home = client.service(Trigger, 'crossstrip_driver/home')
        future = home.call_async(Trigger.Request())
        executor.spin_until_future_complete(future, timeout_sec=30.0)
        assert future.result() is not None and future.result().success
    finally:
        stop(driver)
        executor.shutdown()
        client.node.destroy_node()
        rclpy.try_shutdown(context=context)


def test_the_hub_carries_frames_and_says_one_line_only():
    # python-can-remote's own main logs every connection at DEBUG into a launch's output.
    import subprocess
    import sys

    from crossstrip_testing.isolation import claim_port
    from crossstrip_testing.processes import environment

    port = claim_port()
    hub = subprocess.Popen([sys.executable, '-m', 'crossstrip_ros.slide_sim.hub', '--port',
                            str(port), '--channel', f'quiet-{port}'], env=environment(),
                           stderr=subprocess.PIPE, text=True)
    try:
        first = hub.stderr.readline()
        assert first == f"[hub] virtual CAN channel 'quiet-{port}' on ws://127.0.0.1:{port}/\n"
        url = f'ws://127.0.0.1:{port}/'
        with can.Bus(interface='remote', channel=url) as one, \
                can.Bus(interface='remote', channel=url) as other:
            one.send(can.Message(arbitration_id=0x123, data=[1, 2], is_extended_id=False))
            got = other.recv(5.0)
            assert got is not None and got.arbitration_id == 0x123 and list(got.data) == [1, 2]
    finally:
        assert stop(hub) == 0
    assert hub.stderr.read() == ''          # no connection, config or browser lines
