"""The executor of the nodes that share a thread: the EventsExecutor, or the one asked for."""

from crossstrip_ros.nodes.process import EXECUTOR_VARIABLE, single_threaded_executor, \
    StartupError
import pytest
from rclpy.executors import SingleThreadedExecutor
from std_msgs.msg import String


def _delivered(context, executor):
    """Return the string a node's own subscription took from its publisher on ``executor``."""
    import rclpy

    node = rclpy.create_node('executor_choice', context=context)
    taken = []
    node.create_subscription(String, 'executor_choice', lambda msg: taken.append(msg.data), 10)
    publisher = node.create_publisher(String, 'executor_choice', 10)
    executor.add_node(node)
    try:
        for _ in range(200):                # to a deadline of ~2 s: discovery, then the message
            publisher.publish(String(data='delivered'))
            executor.spin_once(timeout_sec=0.01)
            if taken:
                break
    finally:
        executor.shutdown()
        node.destroy_node()
    return taken[:1]


def test_the_default_is_rclpys_events_executor_and_it_runs_callbacks(context, monkeypatch):
    monkeypatch.delenv(EXECUTOR_VARIABLE, raising=False)
    executor = single_threaded_executor(context)
    assert type(executor).__name__ == 'EventsExecutor'
    assert _delivered(context, executor) == ['delivered']


def test_single_brings_the_single_threaded_executor_back(context, monkeypatch):
    monkeypatch.setenv(EXECUTOR_VARIABLE, 'single')
    executor = single_threaded_executor(context)
    assert isinstance(executor, SingleThreadedExecutor)
    assert _delivered(context, executor) == ['delivered']


def test_another_choice_stops_the_start_naming_both(context, monkeypatch):
    monkeypatch.setenv(EXECUTOR_VARIABLE, 'multi')
    with pytest.raises(StartupError, match="CROSSSTRIP_ROS_EXECUTOR='multi': expected events or "
                                           'single'):
        single_threaded_executor(context)
