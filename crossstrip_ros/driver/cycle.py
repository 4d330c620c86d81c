"""
The driver's control cycle on a thread of its own, outside anything a client can occupy.

The ROS executor's threads can all be taken by callbacks that wait (services, lifecycle
transitions, parameter calls); the cycle that supervises the drives must not queue behind
them. :class:`CycleThread` runs one step at a fixed period, and the work other threads hand it
(:mod:`crossstrip_ros.driver.requests`) as soon as they post it. The heartbeat goes out only
while steps *complete* (see :meth:`SlideMaster.cycle_stalled`): a cycle that stops running, or
whose steps raise, stops the heartbeat, and the drives' consumers fault them.

A step that raises is logged with its traceback (then at most every ``REPEAT_EVERY`` seconds
with the count). ``CYCLE_FAILURES`` in a row fail the cycle closed: ``on_failure(reason)`` is
called once, and the owner withholds the heartbeat for good, quick-stops what it can and
answers every waiting call with the reason.
"""

import logging
import threading
import time
import traceback

_LOG = logging.getLogger(__name__)

REPEAT_EVERY = 5.0      # s between log lines of a step that keeps failing
CYCLE_FAILURES = 3      # steps in a row that raise: the cycle fails closed


class CycleThread:
    """
    Call ``step()`` every ``period`` seconds from a thread of ours, and ``on_wake()`` when woken.

    After a stall (the process was not scheduled) the next step runs at once and the schedule
    starts again from then: no burst of missed steps. ``wake`` (an Event), when set by another
    thread, has ``on_wake()`` run at once, between steps (the posted work); the schedule of
    the steps stays as it was.
    """

    def __init__(self, step, period, name='control-cycle', clock=time.monotonic, wake=None,
                 on_wake=None, on_failure=None):
        self.step = step
        self.period = period
        self.name = name
        self.runs = 0
        self.errors = 0
        self.failing = 0                # steps in a row that raised
        self.failed = ''                # why the cycle failed closed ('' while it did not)
        self.last_error = ''
        self.last_run = None            # clock() when the last step ended
        self._clock = clock
        self._logged = -float('inf')
        self._stop = threading.Event()
        self._wake = wake if wake is not None else threading.Event()
        self._on_wake = on_wake
        self._on_failure = on_failure
        self._thread = threading.Thread(target=self._run, name=name, daemon=True)

    def start(self):
        """Start the cycle; return self."""
        self.last_run = self._clock()
        self._thread.start()
        return self

    def stop(self, timeout=2.0):
        """Stop the cycle (returns once the thread has ended, or after ``timeout``)."""
        self._stop.set()
        self._wake.set()
        if self._thread.is_alive() and self._thread is not threading.current_thread():
            self._thread.join(timeout)

    @property
    def running(self):
        """Return True while the thread cycles."""
        return self._thread.is_alive() and not self._stop.is_set()

    def _run(self):
        clock = self._clock
        deadline = clock()
        while not self._stop.is_set():
            woken = self._wake.wait(max(0.0, deadline - clock()))
            if self._stop.is_set():
                return
            self._wake.clear()
            if woken and self._on_wake is not None:
                self._guarded(self._on_wake)
            if clock() < deadline:
                continue                # woken early: the work only, the step at its time
            self.run_once()
            deadline += self.period
            now = clock()
            if deadline < now:
                deadline = now + self.period

    def _guarded(self, call):
        try:
            call()
        except Exception:               # noqa: B902 - the work's own errors are its callers'
            _LOG.error('%s: running posted work failed (a bug: please report it): %s',
                       self.name, traceback.format_exc().rstrip())

    def run_once(self):
        """Run one step, reporting what it raises; fail closed after CYCLE_FAILURES in a row."""
        try:
            self.step()
        except Exception as error:      # noqa: B902 - the cycle must go on, and say why not
            self._failed(error)
        else:
            self.failing = 0
        self.runs += 1
        self.last_run = self._clock()

    def _failed(self, error):
        self.errors += 1
        self.failing += 1
        self.last_error = f'{type(error).__name__}: {error}'
        now = self._clock()
        if self.errors == 1:
            _LOG.error('%s: a step failed (a bug: please report it): %s', self.name,
                       traceback.format_exc().rstrip())
            self._logged = now
        elif now - self._logged >= REPEAT_EVERY:
            _LOG.error('%s: %d failed steps so far; the last: %s', self.name, self.errors,
                       self.last_error)
            self._logged = now
        if self.failing >= CYCLE_FAILURES and not self.failed:
            self.failed = (f'the control cycle failed {self.failing} steps in a row (the last: '
                           f'{self.last_error})')
            _LOG.error('%s: %s: failing closed', self.name, self.failed)
            if self._on_failure is not None:
                self._guarded(lambda: self._on_failure(self.failed))
