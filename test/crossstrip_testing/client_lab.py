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

    def set_parameters(self, node, values, timeout=10.0):
        """Set parameters of a node of another process (``values``: name -> value); assert."""
        from rcl_interfaces.msg import Parameter as ParameterMsg
        from rcl_interfaces.srv import SetParameters
        from rclpy.parameter import Parameter

        client = self.client.service(SetParameters, f'/{node}/set_parameters')
        assert self.until(client.service_is_ready, timeout), f'{node} has no parameter service'
        request = SetParameters.Request(parameters=[
            ParameterMsg(name=name, value=Parameter(name, value=value).get_parameter_value())
            for name, value in values.items()])
        future = client.call_async(request)
        assert self.until(future.done, timeout), f'{node} did not answer set_parameters'
        refused = [r.reason for r in future.result().results if not r.successful]
        assert not refused, refused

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
