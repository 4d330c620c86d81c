"""
The driver's executor: rclpy's multi-threaded one, with the callbacks that never wait inline.

rclpy's MultiThreadedExecutor hands every ready callback to a worker of its thread pool, and
its own thread goes straight back to rebuilding its wait set. For a joint command that is two
more thread hand-offs, each behind the other's interpreter time: measured in one process with
the simulated drives (bench_driver's set-up, 200 set-points), joint_command reached its
callback after median 0.57 ms, p99 8.8 ms; run in the executor's own thread, as a
single-threaded executor runs it, median 0.24 ms, p99 0.7 ms.

So a callback of an :class:`InlineCallbackGroup` -- one that checks a message and hands it to
the control cycle, and never waits -- runs in the executor's thread; every other callback (the
lifecycle transitions, the services and parameter writes that wait for the drives) runs in the
pool as before, so none of them delays it.
"""

from rclpy.callback_groups import MutuallyExclusiveCallbackGroup
from rclpy.executors import ConditionReachedException, ExternalShutdownException, \
    MultiThreadedExecutor, ShutdownException, TimeoutException


class InlineCallbackGroup(MutuallyExclusiveCallbackGroup):
    """Callbacks that return at once (check, hand on): run in the executor's own thread."""


class InlineFirstExecutor(MultiThreadedExecutor):
    """A MultiThreadedExecutor that runs :class:`InlineCallbackGroup` callbacks inline."""

    # rclpy 7.1.6's MultiThreadedExecutor._spin_once_impl, with the inline branch: the pool's
    # part is the same (submit, then collect what finished and raise what a callback raised).
    def _spin_once_impl(self, timeout_sec=None, wait_condition=lambda: False):
        try:
            handler, entity, _ = self.wait_for_ready_callbacks(timeout_sec, None,
                                                               wait_condition)
        except (ExternalShutdownException, ShutdownException, TimeoutException,
                ConditionReachedException):
            return
        if isinstance(getattr(entity, 'callback_group', None), InlineCallbackGroup):
            handler()
            handler.result()            # what the callback raised, raised here
            return
        self._executor.submit(handler)
        self._futures.append(handler)
        for future in self._futures[:]:
            if future.done():
                self._futures.remove(future)
                future.result()
