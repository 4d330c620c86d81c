"""
Work for the control cycle, handed in by other threads and answered through a Future.

The control cycle is the one owner of the master and its axes. Every other thread -- the ROS
executor's callbacks, the lifecycle transitions, the parameter service -- hands it work
(:meth:`Requests.post`): a callable that the cycle runs between its steps, in the order given,
stops ahead of the rest, and whose result (or exception) completes the Future the caller holds.
Posting wakes the cycle at once, so a command goes out without waiting for the next period.

A caller never waits without a deadline (``Future.result(timeout)``). When the cycle fails
closed (:meth:`Requests.close`), every queued and every later request is answered at once with
the reason.
"""

from collections import deque
from concurrent.futures import Future
import logging
import os
import threading
import traceback

_LOG = logging.getLogger(__name__)


class CycleClosed(Exception):
    """The control cycle takes no more work; the message says why."""


class Requests:
    """The control cycle's inbox of work (any thread posts; the cycle alone runs it)."""

    def __init__(self):
        self._lock = threading.Lock()
        self._queue = deque()
        self._closed = ''              # why no work is taken any more ('' while it is)
        self.wake = threading.Event()  # set by a post: the cycle runs the work at once
        self.done = 0                  # work run so far (the cycle's count)

    def post(self, work, first=False):
        """
        Hand ``work()`` to the cycle; return the Future of its result.

        ``first`` (stops): ahead of the work still queued.
        """
        future = Future()
        with self._lock:
            if self._closed:
                future.set_exception(CycleClosed(self._closed))
                return future
            if first:
                self._queue.appendleft((work, future))
            else:
                self._queue.append((work, future))
        self.wake.set()
        # Hand the interpreter (and the core) to the cycle just woken: else it waits for this
        # thread's next stretch of Python -- an executor's, rebuilding its wait set. Measured
        # (bench_driver's set-up): a joint command's post to its move, median 0.26 -> 0.06 ms.
        os.sched_yield()
        return future

    def run(self):
        """Run the work queued so far, in order (the cycle's thread only)."""
        while True:
            with self._lock:
                if not self._queue:
                    return
                work, future = self._queue.popleft()
            if not future.set_running_or_notify_cancel():
                continue
            try:
                result = work()
            except Exception as error:      # noqa: B902 - answered to its caller, and logged
                _LOG.error('a request to the control cycle failed (a bug: please report '
                           'it): %s', traceback.format_exc().rstrip())
                future.set_exception(error)
            else:
                future.set_result(result)
            self.done += 1

    def close(self, reason):
        """Take no more work: answer what is queued, and every later post, with ``reason``."""
        with self._lock:
            self._closed = reason
            queued, self._queue = list(self._queue), deque()
        for _, future in queued:
            if future.set_running_or_notify_cancel():
                future.set_exception(CycleClosed(reason))

    @property
    def closed(self):
        """Return why no work is taken ('' while it is)."""
        return self._closed
