"""
Our receive callbacks, run by canopen's Notifier thread, never fail silently.

canopen catches what a callback raises and logs ``str(error)`` (no traceback) and goes on; a bug
in a TPDO callback would show only as stale feedback. :class:`CallbackGuard` catches it first:
the first failure is logged at ERROR with its traceback, later ones at most every
``REPEAT_EVERY`` seconds with their count, and the count and the last error are kept for
diagnostics. The callback must not block either way (it runs on the Notifier thread).
"""

import logging
import threading
import time
import traceback

_LOG = logging.getLogger(__name__)

REPEAT_EVERY = 5.0      # s between log lines of a callback that keeps failing


class CallbackGuard:
    """Count and log the exceptions of one axis's receive callbacks."""

    def __init__(self, owner, clock=time.monotonic):
        self.owner = owner
        self.count = 0
        self.last = ''
        self._clock = clock
        self._logged = -float('inf')
        self._lock = threading.Lock()

    def wrap(self, what, callback):
        """Return ``callback`` guarded: what it raises is counted and logged, not raised."""
        def guarded(*args):
            try:
                callback(*args)
            except Exception as error:      # noqa: B902 - reported, never silent
                self._failed(what, error)
        return guarded

    def _failed(self, what, error):
        now = self._clock()
        with self._lock:
            self.count += 1
            count = self.count
            self.last = f'{what} callback: {type(error).__name__}: {error}'
            due = count == 1 or now - self._logged >= REPEAT_EVERY
            if due:
                self._logged = now
        if count == 1:
            _LOG.error('%s: %s callback failed (a bug: please report it): %s', self.owner, what,
                       traceback.format_exc().rstrip())
        elif due:
            _LOG.error('%s: %d receive callback failures so far; the last: %s', self.owner,
                       count, self.last)
