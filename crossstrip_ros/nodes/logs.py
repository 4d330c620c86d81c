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

    def put(self, logger, level, text, context=None):
        """
        Queue a line for an rclpy logger; ``level`` is one of LEVELS. Never blocks.

        With ``context`` (the node's), a line written once it has shut down goes to
        :func:`after_shutdown` instead: the node's rosout publisher is gone by then.
        """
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
        self._queue.put((logger, level, text, context))

    def flush(self, timeout=1.0):
        """Wait until every line queued so far is written; return False if time ran out."""
        with self._written:
            target = self._put
            return self._written.wait_for(lambda: self._done >= target, timeout)

    def _run(self):
        while True:
            logger, level, text, context = self._queue.get()
            try:
                if context is not None and not context.ok():
                    logger = after_shutdown(logger)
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


def after_shutdown(logger):
    """
    Return the logger for a node's lines once its context has shut down (after a signal).

    A child logger the node never made: it writes to the console and the log file but not to
    rosout, whose publisher is gone (rcl would print 'Failed to publish log message to rosout'
    for every such line).
    """
    import rclpy.logging

    return rclpy.logging.get_logger(f'{logger.name}.shutdown')


BACKGROUND = LogThread()
