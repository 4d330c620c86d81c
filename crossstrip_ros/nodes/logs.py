"""
Log lines written from a thread of their own, for threads that must never wait.

rclpy's logger names each line's caller by inspecting the stack and, at a call site's first
line, every loaded module: measured 80-300 ms in the driver's process. The control cycle, our
heartbeat and canopen's receive thread cannot stop that long (a withheld heartbeat faults the
drives), so what they log goes through :data:`BACKGROUND`: queued at once, written in order by
its thread. ``flush()`` waits until what was queued is written (at the end of the process).
"""

import queue
import threading

LEVELS = ('debug', 'info', 'warning', 'error')


class LogThread:
    """Write (logger, level, text) lines from one daemon thread, in the order given."""

    def __init__(self):
        self._queue = queue.SimpleQueue()
        self._thread = None
        self._start_lock = threading.Lock()
        self._written = threading.Condition()
        self._put = self._done = 0

    def put(self, logger, level, text):
        """Queue a line for an rclpy logger; ``level`` is one of LEVELS. Never blocks."""
        if level not in LEVELS:
            raise ValueError(f'log level must be one of {LEVELS}, got {level!r}')
        if self._thread is None:
            with self._start_lock:
                if self._thread is None:
                    self._thread = threading.Thread(target=self._run, name='log-writer',
                                                    daemon=True)
                    self._thread.start()
        with self._written:
            self._put += 1
        self._queue.put((logger, level, text))

    def flush(self, timeout=1.0):
        """Wait until every line queued so far is written; return False if time ran out."""
        with self._written:
            target = self._put
            return self._written.wait_for(lambda: self._done >= target, timeout)

    def _run(self):
        while True:
            logger, level, text = self._queue.get()
            try:
                write(logger, level, text)
            except Exception:       # noqa: B902 - a logger gone at shutdown: nothing to say it on
                pass
            with self._written:
                self._done += 1
                self._written.notify_all()


def write(logger, level, text):
    """Write one line at ``level``: one call per severity, as rclpy ties a severity to a site."""
    if level == 'error':
        logger.error(text)
    elif level == 'warning':
        logger.warning(text)
    elif level == 'info':
        logger.info(text)
    else:
        logger.debug(text)


BACKGROUND = LogThread()
