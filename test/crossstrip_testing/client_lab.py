"""
A user's client node beside processes: what every process test's lab is built on.

The client node (:class:`crossstrip_testing.rig.Client`) has a context and an executor of
its own; the lab waits on what it hears (``until``, ``wait_state``) and, at ``close``, stops
the processes it was given, last started first stopped.
"""

from crossstrip_testing.processes import stop
from crossstrip_testing.rig import Client, spin_until, values


class ClientLab:
    """A client node of its own and the processes a test starts beside it."""

    def __init__(self, name, domain=None):
        import rclpy
        from rclpy.executors import SingleThreadedExecutor

        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=domain)
        self.client = Client(self.context, name)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.client.node)

    def until(self, predicate, timeout=20.0):
        """Spin until ``predicate()`` holds (True) or ``timeout`` s have passed (False)."""
        return spin_until(self.executor, predicate, timeout)

    def driver_state(self):
        """Return the latest driver_state as (message, values), or (None, {})."""
        states = self.client.driver_states
        return (states[-1].message, values(states[-1])) if states else (None, {})

    def wait_state(self, state, timeout=30.0):
        """Wait for driver_state to say ``state``; fail with the latest one if it does not."""
        assert self.until(lambda: self.driver_state()[0] == state, timeout), \
            self.driver_state()

    def processes(self):
        """Return the processes to stop at ``close``, in the order they were started."""
        return []

    def close(self):
        """Stop the processes, then the client node and its context."""
        import rclpy

        for process in reversed(self.processes()):
            if process is not None:
                stop(process)
        from crossstrip_ros.nodes.lifetime import destroy_actions

        self.executor.shutdown()
        destroy_actions(self.client.node)       # a lab's action client
        self.client.node.destroy_node()
        rclpy.try_shutdown(context=self.context)
