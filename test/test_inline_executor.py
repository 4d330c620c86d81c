"""The driver's executor: inline callbacks in its own thread, the others in its pool."""

import threading
import time

from crossstrip_ros.nodes.inline_executor import InlineCallbackGroup, InlineFirstExecutor
import pytest
from rclpy.callback_groups import ReentrantCallbackGroup


@pytest.fixture
def node(context):
    import rclpy

    made = rclpy.create_node('inline_executor', context=context)
    yield made
    made.destroy_node()


def _spin_until(executor, done, timeout=5.0):
    deadline = time.monotonic() + timeout
    while not done() and time.monotonic() < deadline:
        executor.spin_once(timeout_sec=0.05)
    return done()


def test_inline_callbacks_run_in_the_spinning_thread_and_the_rest_in_the_pool(context, node):
    threads = {'inline': set(), 'pool': set()}
    waiting, left = threading.Event(), []

    def waits():
        # A callback that waits (a transition, a service) must not hold the inline ones up.
        threads['pool'].add(threading.get_ident())
        waiting.wait(5.0)
        left.append(True)

    ticks = []

    def ticked():
        threads['inline'].add(threading.get_ident())
        ticks.append(time.monotonic())

    blocking = node.create_guard_condition(waits, callback_group=ReentrantCallbackGroup())
    executor = InlineFirstExecutor(num_threads=2, context=context)
    executor.add_node(node)
    try:
        for busy in (1, 2):                 # both pool threads taken by a waiting callback
            blocking.trigger()
            assert _spin_until(executor, lambda: len(threads['pool']) >= busy)
        node.create_timer(0.01, ticked, callback_group=InlineCallbackGroup())
        assert _spin_until(executor, lambda: len(ticks) >= 20), len(ticks)
        assert not left                     # ... all the while the pool waited
        assert threads['inline'] == {threading.get_ident()}
        assert threading.get_ident() not in threads['pool']
    finally:
        waiting.set()
        _spin_until(executor, lambda: len(left) == len(threads['pool']))
        executor.shutdown()


def test_what_an_inline_callback_raises_comes_out_of_spin_once(context, node):
    def fails():
        raise RuntimeError('a bug in an inline callback')

    node.create_timer(0.01, fails, callback_group=InlineCallbackGroup())
    executor = InlineFirstExecutor(num_threads=2, context=context)
    executor.add_node(node)
    try:
        with pytest.raises(RuntimeError, match='a bug in an inline callback'):
            _spin_until(executor, lambda: False, timeout=2.0)
    finally:
        executor.shutdown()
