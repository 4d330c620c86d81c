"""
The master's own periodic frames (heartbeat, SYNC), from a thread of this process.

Not the interface's cyclic transmission: some interfaces (the python-can-remote hub, adapters
with on-board cyclic messages) keep sending after the process dies, and then the drives would
not notice that the master is gone. And never silently dead: a failed send is counted and kept,
the thread never ends on an error, and :attr:`PeriodicSender.age` tells the master how long
nothing went out, so it can say so and stop the slides before the drives fault on their own.

A sender may be tied to what it stands for: ``withhold()`` is asked before each frame and
returns why the frame must not go out ('' to send). The heartbeat is withheld while the
master's control cycle is not running, so that the drives' consumers fault them as they would
for a dead process.
"""

import logging
import threading
import time

from crossstrip_ros.driver.schedule import run_on_schedule

_LOG = logging.getLogger(__name__)


class PeriodicSender:
    """
    Send one frame every ``period`` seconds from a thread of ours.

    After a stall (the process was not scheduled) the next frame goes out at once and the
    schedule starts again from then: no burst of missed frames.
    """

    def __init__(self, network, can_id, data, period, name, withhold=None):
        self.network = network
        self.can_id = can_id
        self.data = bytes(data)
        self.period = period
        self.name = name
        self.sent = 0
        self.errors = 0
        self.failing = 0               # failed sends since the last one that went out
        self.last_error = ''
        self.last_sent = None          # time.monotonic() of the last frame sent
        self.crashed = ''              # why the thread ended, if it ended by itself
        self.withhold = withhold
        self.withheld = 0              # frames not sent because withhold() said why
        self._withheld_now = 0         # ... in the present stall
        self.withholding = ''          # why frames are being withheld now ('' when sent)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name=f'{name}-sender', daemon=True)

    def start(self):
        """Start sending; return self."""
        self.last_sent = time.monotonic()
        self._thread.start()
        return self

    def stop(self):
        """Stop sending (returns once the thread has ended)."""
        self._stop.set()
        if self._thread.is_alive() and self._thread is not threading.current_thread():
            self._thread.join(2.0)

    @property
    def running(self):
        """Return True while the thread sends (it was started, not stopped, not crashed)."""
        return self._thread.is_alive() and not self._stop.is_set()

    def age(self, now=None):
        """Return the seconds since the last frame went out."""
        now = time.monotonic() if now is None else now
        return now - self.last_sent

    def _run(self):
        try:
            run_on_schedule(self._stop, lambda: self.period, self._send_one)
        except BaseException as error:    # noqa: B902 - the thread must never end unseen
            self.crashed = f'{type(error).__name__}: {error}'
            _LOG.error('%s sender stopped: %s', self.name, self.crashed)

    def _send_one(self):
        why = self.withhold() if self.withhold is not None else ''
        if why:
            self.withheld += 1
            self._withheld_now += 1
            if not self.withholding:
                # A warning: a frame or two withheld is within the drives' consumer time; if
                # it lasts longer they fault, and that fault is reported as an error.
                _LOG.warning('%s withheld: %s; the drives fault if it lasts their consumer '
                             'time', self.name, why)
            self.withholding = why
            return
        if self.withholding:
            _LOG.warning('%s sent again after %d withheld frames', self.name,
                         self._withheld_now)
            self.withholding = ''
            self._withheld_now = 0
        try:
            self.network.send_message(self.can_id, self.data)
        except Exception as error:        # noqa: B902 - any interface's send error is counted
            self.errors += 1
            text = f'{type(error).__name__}: {error}'
            if text != self.last_error:
                _LOG.error('%s not sent: %s', self.name, text)
            self.last_error = text
            self.failing += 1
            return
        self.sent += 1
        self.failing = 0
        self.last_sent = time.monotonic()
