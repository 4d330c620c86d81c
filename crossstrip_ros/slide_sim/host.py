"""Run simulated drives on a python-can bus in real time."""

import logging
import threading
import time

import can

_LOG = logging.getLogger(__name__)


class DriveHost:
    """
    A thread that connects :class:`SimulatedDrive` objects to one python-can bus.

    It delivers every received frame to every drive, advances them every ``period`` seconds
    and sends what they answer. Fault injection from another thread goes through :meth:`locked`
    so it never interleaves with a frame or a tick.

    Parameters
    ----------
    bus : can.BusABC
        The bus, owned by the caller (closed by them after :meth:`stop`).
    drives : list of SimulatedDrive
    period : float
        Tick period, s.

    """

    def __init__(self, bus, drives, period=0.001):
        self.bus = bus
        self.drives = list(drives)
        self.period = period
        self._lock = threading.RLock()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name='slide-sim', daemon=True)
        self.error = None

    def start(self):
        """Start the drives' thread; return self."""
        self._thread.start()
        return self

    def stop(self, timeout=2.0):
        """Stop the thread (the bus stays open)."""
        self._stop.set()
        self._thread.join(timeout)

    def __enter__(self):
        return self.start()

    def __exit__(self, *exc):
        self.stop()

    def locked(self):
        """Return the lock that serialises access to the drives (use as a context manager)."""
        return self._lock

    def now(self):
        """Return the drives' clock, s."""
        return time.monotonic()

    def _send(self, frames):
        for can_id, data in frames:
            try:
                self.bus.send(can.Message(arbitration_id=can_id, data=data,
                                          is_extended_id=False))
            except can.CanError as error:
                _LOG.warning('slide_sim could not send 0x%03X: %s', can_id, error)

    def _run(self):
        next_tick = time.monotonic()
        try:
            while not self._stop.is_set():
                message = self.bus.recv(timeout=max(0.0, next_tick - time.monotonic()))
                now = time.monotonic()
                if message is not None and not message.is_error_frame \
                        and not message.is_remote_frame and not message.is_extended_id:
                    with self._lock:
                        for drive in self.drives:
                            self._send(drive.receive(message.arbitration_id, message.data, now))
                if now >= next_tick:
                    with self._lock:
                        for drive in self.drives:
                            self._send(drive.tick(now))
                    next_tick = max(next_tick + self.period, now)
        except Exception as error:      # noqa: B902 - reported to the owner, never silent
            self.error = error
            _LOG.exception('slide_sim thread stopped')
