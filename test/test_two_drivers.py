"""
Two robots on one CAN bus: two drivers, distinct node ids and master node ids, two namespaces.

doc/driver.md's "Two robots" promises that one bus serves both when the node ids differ: each
driver's commands reach its own drives only, and each driver's heartbeat is watched by its own
drives only, so a driver that dies faults its robot and leaves the other running. slide_sim
simulates four drives on one loopback hub; the drivers and a client here are processes and a
node of their own.
"""

import signal
import time

import can
from crossstrip_testing import Client, FAST_MOTION, spin_until, values
from crossstrip_testing.can_tools import Recorder
from crossstrip_testing.processes import driver_on_hub, ros_args, start_slide_sim, stop
import pytest
import rclpy
from rclpy.executors import SingleThreadedExecutor
from sensor_msgs.msg import JointState

pytestmark = pytest.mark.lab      # the tier (doc/tests-and-benchmarks.md)

ROBOTS = {'left': {'node_ids': [1, 2], 'master_node_id': 127},
          'right': {'node_ids': [3, 4], 'master_node_id': 126}}
# The drives' consumer time and our supervision at a busy machine's margins (the defaults).
STAY_READY = 2.0       # s the surviving robot is watched after the other's driver dies


@pytest.fixture
def bus(hub, tmp_path):
    sim = start_slide_sim(hub.url, '--node-ids', '1', '2', '3', '4', stderr=None)
    logs = {name: open(tmp_path / f'{name}.log', 'w') for name in ROBOTS}
    drivers = {name: driver_on_hub(hub.url, '-r', f'__ns:=/{name}',
                                   *ros_args(dict(FAST_MOTION, **ids)), stderr=logs[name])
               for name, ids in ROBOTS.items()}
    # The frames on the hub, stamped by the hub's clock: what the drives were sent, and when.
    frames = can.Bus(interface='remote', channel=hub.url)
    recorder = Recorder()
    notifier = can.Notifier(frames, [recorder], timeout=0.05)
    context = rclpy.Context()
    rclpy.init(context=context)
    clients = {name: Client(context, 'two_robot_client', namespace=f'/{name}')
               for name in ROBOTS}
    executor = SingleThreadedExecutor(context=context)
    for client in clients.values():
        executor.add_node(client.node)
    yield drivers, clients, executor, Evidence(recorder, tmp_path)
    executor.shutdown()
    for client in clients.values():
        client.node.destroy_node()
    rclpy.try_shutdown(context=context)
    for driver in drivers.values():
        stop(driver)
    stop(sim)
    notifier.stop()
    frames.shutdown()
    for log in logs.values():
        log.close()


class Evidence:
    """What a failure says: the right master's heartbeat as the hub carried it, its log."""

    def __init__(self, recorder, logs):
        self.recorder, self.logs = recorder, logs

    def __call__(self, since):
        stamps = [stamp for stamp, _ in self.recorder.stamped(0x700 + ROBOTS['right'][
            'master_node_id'])]
        gaps = [(later - earlier, earlier - since) for earlier, later in zip(stamps, stamps[1:])]
        worst = max(gaps, default=(0.0, 0.0))
        lines = (self.logs / 'right.log').read_text().splitlines()
        said = [line for line in lines if 'WARN' in line or 'ERROR' in line][-6:]
        return (f'the right master heartbeat on the hub: longest gap {worst[0] * 1e3:.0f} ms, '
                f'{worst[1]:+.2f} s from the kill; the right driver said: {said}')


def state(client):
    return client.driver_states[-1].message if client.driver_states else None


def joints(client):
    return client.joint_states[-1].position if client.joint_states else None


@pytest.mark.slow
def test_two_drivers_share_one_bus_and_each_drives_and_watches_its_own(bus):
    drivers, clients, executor, evidence = bus
    left, right = clients['left'], clients['right']
    assert spin_until(executor, lambda: state(left) == 'ready' and state(right) == 'ready'
                      and joints(left) is not None and joints(right) is not None, 60.0), \
        (state(left), state(right))
    start_right = list(joints(right))

    # A command to the left robot moves the left drives and nothing of the right robot.
    left.joint_command.publish(JointState(name=['q1'], position=[0.002]))
    assert spin_until(executor, lambda: abs(joints(left)[0] - 0.002) < 1e-6, 20.0), joints(left)
    assert list(joints(right)) == pytest.approx(start_right, abs=1e-9)

    # The left driver dies without a word: its drives fault on the missing heartbeat, the
    # right robot's drives watch the right driver only and stay ready; the right robot moves.
    killed = time.time()                # the hub's clock
    drivers['left'].send_signal(signal.SIGKILL)
    drivers['left'].wait(10.0)
    assert not spin_until(executor, lambda: state(right) != 'ready', STAY_READY), \
        (state(right), values(right.driver_states[-1]), evidence(killed))
    right.joint_command.publish(JointState(name=['q1'], position=[-0.002]))
    assert spin_until(executor, lambda: abs(joints(right)[0] + 0.002) < 1e-6, 20.0), \
        joints(right)
    assert state(right) == 'ready'
