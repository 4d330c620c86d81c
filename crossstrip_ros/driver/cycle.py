"""
The driver's control cycle on a thread of its own, outside anything a client can occupy.

The ROS executor's threads can all be taken by callbacks that wait (services, lifecycle
transitions, parameter calls); the cycle that supervises the drives must not queue behind
them. :class:`CycleThread` runs one step at a fixed period and keeps when it last ran, which
the heartbeat checks before each frame (see :meth:`SlideMaster.cycle_alive`): a cycle that
stops running stops the heartbeat, and the drives' consumers fault them.

A step that raises is logged with its traceback (then at most every ``REPEAT_EVERY`` seconds
with the count) and the cycle goes on: it never ends unseen.
"""

import logging
import threading
import time
import traceback

from crossstrip_ros.driver.schedule import run_on_schedule

_LOG = logging.getLogger(__name__)

REPEAT_EVERY = 5.0      # s between log lines of a step that keeps failing


class CycleThread:
    """
    Call ``step()`` every ``period`` seconds from a thread of ours.

    After a stall (the process was not scheduled) the next step runs at once and the schedule
    starts again from then: no burst of missed steps.
    """

    def __init__(self, step, period, name='control-cycle', clock=time.monotonic):
        self.step = step
        self.period = period
        self.name = name
        self.runs = 0
        self.errors = 0
        self.last_error = ''
        self.last_run = None            # clock() when the last step ended
        self._clock = clock
        self._logged = -float('inf')
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name=name, daemon=True)

    def start(self):
        """Start the cycle; return self."""
        self.last_run = self._clock()
        self._thread.start()
        return self

    def stop(self, timeout=2.0):
        """Stop the cycle (returns once the thread has ended, or after ``timeout``)."""
        self._stop.set()
        if self._thread.is_alive() and self._thread is not threading.current_thread():
            self._thread.join(timeout)

    @property
    def running(self):
        """Return True while the thread cycles."""
        return self._thread.is_alive() and not self._stop.is_set()

    def _run(self):
        run_on_schedule(self._stop, lambda: self.period, self.run_once, self._clock)

    def run_once(self):
        """Run one step, reporting what it raises."""
        try:
            self.step()
        except Exception as error:      # noqa: B902 - the cycle must go on, and say why not
            self._failed(error)
        self.runs += 1
        self.last_run = self._clock()

    def _failed(self, error):
        self.errors += 1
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
