"""
Every CAN frame the driver sends and receives, into a file in one of python-can's formats.

The format is the file name's: ``.log`` candump, ``.asc`` Vector ASCII, ``.blf`` Vector
binary, ``.csv``, ``.txt`` (python-can's ``can.Logger``). A frame is handed on by the thread
that sent or received it -- canopen's receive thread among them, which must never wait -- into
a queue, and written by a thread of its own; a sent frame is stamped when it went out, a
received one keeps the bus's stamp. ``close()`` writes what is queued and ends the file.
"""

import copy
import logging
import queue
import threading
import time

import can

_LOG = logging.getLogger('crossstrip_ros.driver.master')


class CanLogError(ValueError):
    """The log file cannot be written (the message says which and why)."""


class CanLog(can.Listener):
    """A listener for received frames, and the wrapper of a bus's ``send`` for sent ones."""

    def __init__(self, path):
        try:
            self._writer = can.Logger(path)
        except (OSError, ValueError) as error:
            raise CanLogError(f'can_log {path!r}: {error}') from None
        self.path = path
        self.failed = ''               # why writing stopped ('' while it goes on)
        self._queue = queue.SimpleQueue()
        self._thread = threading.Thread(target=self._write, name='can-log', daemon=True)
        self._thread.start()

    def on_message_received(self, msg):
        """Queue a received frame (canopen's receive thread: never waits)."""
        self._queue.put(msg)

    def sent(self, msg):
        """Queue a frame just sent, stamped now."""
        frame = copy.copy(msg)
        frame.timestamp, frame.is_rx = time.time(), False
        self._queue.put(frame)

    def wrap(self, bus):
        """Log every frame ``bus.send`` sends from now on (until :meth:`unwrap`)."""
        send = bus.send

        def logged(msg, timeout=None):
            send(msg, timeout)
            self.sent(msg)
        bus.send = logged
        return bus

    @staticmethod
    def unwrap(bus):
        """Give ``bus`` its own send back (a bus the caller lent keeps no trace of us)."""
        bus.__dict__.pop('send', None)

    def _write(self):
        while True:
            frame = self._queue.get()
            if frame is None:
                return
            if self.failed:
                continue                # drained, not kept: the queue must not grow
            try:
                self._writer.on_message_received(frame)
            except Exception as error:      # noqa: B902 - a full disk must not stop the robot
                self.failed = str(error)
                _LOG.error('can_log %s: writing failed, logging stops: %s', self.path, error)

    def close(self, timeout=2.0):
        """Write what is queued, then end the file."""
        self._queue.put(None)
        self._thread.join(timeout)
        self._writer.stop()
