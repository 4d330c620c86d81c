"""
A client of the ``move_tip`` action for scripts and CLIs: send, follow, cancel.

Like the other clients it runs in a script's thread while its node spins elsewhere: the
answers, the feedback and the result come on the node's thread and are handed over through a
condition, so the script prints them in order.
"""

import threading
import time

ANSWER_WAIT = 2.0     # s for a goal's answer before it is sent again
SERVER_CHECK = 0.25   # s between looks at whether the action server is still there
SERVER_GONE = 'server gone'    # what follow returns when the server went away mid-goal


class MoveTipClient:
    """Send tip goals through the ``move_tip`` action and follow them."""

    def __init__(self, node):
        from crossstrip_interfaces.action import MoveTip
        from rclpy.action import ActionClient

        self._goal_type = MoveTip.Goal
        self._changed = threading.Condition()
        self._feedback = []
        self._results = {}           # goal UUID -> the Future of its result
        self.action = ActionClient(node, MoveTip, 'move_tip')

    def wait_for_server(self, timeout):
        """Return True once the action server is there (False after ``timeout`` s)."""
        return self.action.wait_for_server(timeout_sec=timeout)

    def send(self, target, timeout):
        """
        Send a goal (a PointStamped); return its goal handle once answered, or None.

        A goal unanswered for ``ANSWER_WAIT`` is sent again: a server that has not yet
        discovered this client cannot answer it (and cancels what it could not answer).
        """
        deadline = time.monotonic() + timeout
        while True:
            future = self.action.send_goal_async(self._goal_type(target=target),
                                                 feedback_callback=self._on_feedback)
            remaining = deadline - time.monotonic()
            handle = self._wait(future, min(ANSWER_WAIT, max(remaining, 0.0)))
            if handle is not None or time.monotonic() >= deadline:
                return handle

    def cancel(self, handle, timeout):
        """Ask to cancel the goal; return the cancel response, or None."""
        return self._wait(handle.cancel_goal_async(), timeout)

    def follow(self, handle, timeout, on_feedback):
        """
        Wait for the goal's result; return it (status, result), or None after ``timeout`` s.

        ``on_feedback(feedback)`` is called for every feedback message, in this thread.
        Returns SERVER_GONE once the action server has left the graph (its process ended) for
        two looks in a row: its result will never come.
        """
        key = bytes(handle.goal_id.uuid)
        if key not in self._results:            # asked once per goal, followed again after a
            self._results[key] = handle.get_result_async()     # cancel
            self._results[key].add_done_callback(lambda _: self._notify())
        result = self._results[key]
        deadline = time.monotonic() + timeout
        absent = 0
        with self._changed:
            while True:
                feedback, self._feedback = self._feedback, []
                for each in feedback:
                    on_feedback(each)
                if result.done():
                    return result.result().status, result.result().result
                absent = 0 if self.action.server_is_ready() else absent + 1
                if absent >= 2:
                    return SERVER_GONE
                remaining = deadline - time.monotonic()
                if remaining <= 0.0:
                    return None
                self._changed.wait(min(remaining, SERVER_CHECK))

    def _on_feedback(self, message):
        with self._changed:
            self._feedback.append(message.feedback)
            self._changed.notify_all()

    def _notify(self):
        with self._changed:
            self._changed.notify_all()

    @staticmethod
    def _wait(future, timeout):
        done = threading.Event()
        future.add_done_callback(lambda _: done.set())
        done.wait(timeout)
        return future.result() if future.done() else None
