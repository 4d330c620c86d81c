"""
Two robots on one CAN bus: two drivers, distinct node ids and master node ids, two namespaces.

doc/driver.md's "Two robots" promises that one bus serves both when the node ids differ: each
driver's commands reach its own drives only, and each driver's heartbeat is watched by its own
drives only, so a driver that dies faults its robot and leaves the other running. slide_sim
simulates four drives on one loopback hub; the drivers and a client here are processes and a
node of their own.
"""

import signal

from crossstrip_testing import Client, FAST_MOTION, spin_until, values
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
def bus(hub):
    sim = start_slide_sim(hub.url, '--node-ids', '1', '2', '3', '4', stderr=None)
    drivers = {name: driver_on_hub(hub.url, '-r', f'__ns:=/{name}',
                                   *ros_args(dict(FAST_MOTION, **ids)), stderr=None)
               for name, ids in ROBOTS.items()}
    context = rclpy.Context()
    rclpy.init(context=context)
    clients = {name: Client(context, 'two_robot_client', namespace=f'/{name}')
               for name in ROBOTS}
    executor = SingleThreadedExecutor(context=context)
    for client in clients.values():
        executor.add_node(client.node)
    yield drivers, clients, executor
    executor.shutdown()
    for client in clients.values():
        client.node.destroy_node()
    rclpy.try_shutdown(context=context)
    for driver in drivers.values():
        stop(driver)
    stop(sim)


def state(client):
    return client.driver_states[-1].message if client.driver_states else None


def joints(client):
    return client.joint_states[-1].position if client.joint_states else None


@pytest.mark.slow
def test_two_drivers_share_one_bus_and_each_drives_and_watches_its_own(bus):
    drivers, clients, executor = bus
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
    drivers['left'].send_signal(signal.SIGKILL)
    drivers['left'].wait(10.0)
    assert not spin_until(executor, lambda: state(right) != 'ready', STAY_READY), \
        (state(right), values(right.driver_states[-1]))
    right.joint_command.publish(JointState(name=['q1'], position=[-0.002]))
    assert spin_until(executor, lambda: abs(joints(right)[0] + 0.002) < 1e-6, 20.0), \
        joints(right)
    assert state(right) == 'ready'
