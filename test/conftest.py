"""Test-session set-up: keep DDS on loopback and on a domain of this session's own."""

import os
import random

# Before anything imports rclpy: Fast DDS must never discover beyond loopback, and parallel
# test runs on one machine must not see each other's nodes.
os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
os.environ['ROS_DOMAIN_ID'] = str(random.SystemRandom().randint(1, 100))


import time  # noqa: E402
import uuid  # noqa: E402

import can  # noqa: E402
import canopen  # noqa: E402
from helpers import Recorder  # noqa: E402
import pytest  # noqa: E402

# Every disconnect waits up to one notifier cycle; keep it short in tests.
canopen.Network.NOTIFIER_CYCLE = 0.02


@pytest.fixture
def channel():
    """Return a virtual CAN channel name of this test's own; assert nothing leaks from it."""
    name = f'test-{uuid.uuid4().hex[:12]}'
    yield name
    from can.interfaces import virtual
    deadline = time.monotonic() + 2.0
    while name in virtual.channels and time.monotonic() < deadline:
        time.sleep(0.01)
    assert name not in virtual.channels, 'a bus on the test channel was left open'


@pytest.fixture
def recorder(channel):
    """Record every frame on the test channel."""
    bus = can.Bus(interface='virtual', channel=channel)
    listener = Recorder()
    notifier = can.Notifier(bus, [listener], timeout=0.02)
    yield listener
    notifier.stop()
    bus.shutdown()
