"""
The driver node's services: each answers when what it started is over.

A service hands its work to the control cycle (:mod:`crossstrip_ros.driver.requests`): the
cycle starts what it asks and, when there is something to wait for, keeps a waiter whose
condition it judges every step; the call waits on that Future with a deadline
(``service_timeout``, and ``REQUEST_TIMEOUT`` for the cycle to take the work at all), never
without one. At most ``MAX_WAITING_CALLS`` enable-true/home/recover and ``MAX_WAITING_STOPS``
halt/enable-false calls wait at once: one more enable/home/recover is refused as busy, one
more stop still stops and answers at once. At shutdown, and when the cycle fails closed,
every waiting call is answered at once. (rclpy 7.1.6's coroutines would hold no executor
thread, but lose resumptions of a future set from another thread: ros2/rclpy#1467.)
:class:`Services` is a part of :class:`DriverNode`.
"""

from concurrent.futures import Future, TimeoutError as FutureTimeout
import time
import traceback
from typing import NamedTuple

from crossstrip_ros.cia402.statemachine import State
from crossstrip_ros.driver.requests import CycleClosed
from crossstrip_ros.driver.state import DriverState
from crossstrip_ros.nodes.driver_parameters import ANSWER_MARGIN, MAX_WAITING_CALLS, \
    MAX_WAITING_STOPS, REQUEST_TIMEOUT
from crossstrip_ros.nodes.logs import BACKGROUND

STOPPING = 'the driver is stopping'     # the answer of every wait once release_waiting ran


class Waiter(NamedTuple):
    """A call waiting for ``done()`` (judged by the cycle each step) or its deadline."""

    done: object
    deadline: float
    verb: str
    timeout: float
    answer: Future


def _listed(verbs):
    """Return 'recover', 'recover and home', 'home, recover and home'."""
    return verbs[0] if len(verbs) == 1 else ', '.join(verbs[:-1]) + ' and ' + verbs[-1]


class Services:
    """The services of the driver node (a part of DriverNode)."""

    # -- any thread: hand work to the cycle, wait with a deadline ---------------------------

    def _ask(self, work, timeout, first=False, verb=''):
        """
        Run ``work()`` on the control cycle; return its (success, message).

        ``work`` returns (success, message) or a Future of it (a waiter the cycle answers);
        ``timeout`` bounds that wait. A cycle that does not take the work, or does not answer,
        is an answer too (its message starts with ``verb``): the call never waits without a
        deadline.
        """
        said = f'{verb}: ' if verb else ''
        result = self._result(self._requests.post(work, first=first), REQUEST_TIMEOUT,
                              'take the request', said)
        if isinstance(result, Future):
            result = self._result(result, timeout + ANSWER_MARGIN, 'answer', said)
        return result

    def _result(self, future, timeout, what, said=''):
        """
        Return the Future's result, or why it did not come.

        It waits until ``timeout``, and less when the cycle stops stepping: a cycle whose last
        step ended over REQUEST_TIMEOUT ago answers nothing more (it hangs; its heartbeat is
        withheld and the drives fault on their consumer), so the call is answered so.
        """
        deadline = time.monotonic() + timeout
        while True:
            try:
                return future.result(min(max(deadline - time.monotonic(), 0.0), 0.1))
            except FutureTimeout:
                hung = self._cycle_hung()
                if hung:
                    return False, f'{said}the control cycle did not {what}: {hung}'
                if time.monotonic() >= deadline:
                    return False, (f'{said}the control cycle did not {what} within '
                                   f'{timeout:g} s ({self._cycle_health()})')
            except CycleClosed as closed:
                return False, f'{said}{closed}'

    def _cycle_hung(self):
        """Return why the cycle answers nothing (it is gone, or has not stepped lately), or ''."""
        cycle = self._cycle
        if cycle is None or not cycle.running:
            return 'it is not running'
        since = time.monotonic() - cycle.last_run if cycle.last_run is not None else 0.0
        if since > REQUEST_TIMEOUT:
            return (f'its last step ended {since:.3f} s ago (it hangs: our heartbeat is '
                    f'withheld, the drives fault on their heartbeat consumer)')
        return ''

    def _cycle_health(self):
        cycle = self._cycle
        if cycle is None or not cycle.running:
            return 'it is not running'
        if cycle.failed:
            return cycle.failed
        since = time.monotonic() - cycle.last_run if cycle.last_run is not None else 0.0
        return f'its last step ended {since:.3f} s ago'

    # -- the control cycle: waiters -----------------------------------------------------------

    def _until(self, verb, done, timeout):
        """Return a Future of ``done()``'s first (success, message), or of the timeout's."""
        answer = Future()
        result = done()
        if result is None and self._stopping:
            result = False, f'{verb}: {self._stopping}'
        if result is not None:
            answer.set_result(result)
        else:
            self._waiters.append(Waiter(done, time.monotonic() + timeout, verb, timeout,
                                        answer))
        return answer

    def _answer_waiters(self):
        """Resolve the waiting calls whose condition now holds or whose time is up."""
        if not self._waiters:
            return
        now = time.monotonic()
        waiting = []
        for waiter in self._waiters:
            try:
                result = waiter.done()
            except Exception as error:   # noqa: B902 - answered, logged, never lost
                self._log('error', f'{waiter.verb}: the wait failed (a bug: please report it): '
                                   f'{traceback.format_exc().rstrip()}')
                result = False, f'{waiter.verb} failed: {type(error).__name__}: {error}'
            if result is None and now >= waiter.deadline:
                reason = self.master.reason if self.master is not None else self._refusal()
                result = False, f'not done within service_timeout {waiter.timeout} s: {reason}'
            if result is None:
                waiting.append(waiter)
            elif not waiter.answer.done():
                waiter.answer.set_result(result)
        self._waiters = waiting

    def _fail_waiters(self, reason):
        waiting, self._waiters = self._waiters, []
        for waiter in waiting:
            waiter.answer.set_result((False, f'{waiter.verb}: {reason}'))

    def release_waiting(self):
        """
        Answer every waiting call and transition at once, and every call after: we stop.

        The process ends without waiting for their timeouts.
        """
        self._stopping = STOPPING
        self._requests.post(lambda: self._fail_waiters(STOPPING), first=True)

    # -- the conditions (judged by the cycle) -------------------------------------------------

    def _ready_for_motion(self, verb, not_homed_ok=False):
        state = self.master.state
        if state is DriverState.READY:
            return True, f'{verb}: ready for motion'
        if not_homed_ok and state is DriverState.HALTED and \
                self.master.reason.startswith('not homed'):
            return True, f'{verb}: {self.master.reason}'
        if state not in (DriverState.STARTING, DriverState.HOMING):
            return False, f'{verb}: {self.master.reason}'
        return None

    def _halted(self, verb):
        """Both drives quick-stopped (or already stopped: disabled, in fault)."""
        stopped = (State.QUICK_STOP_ACTIVE, State.SWITCH_ON_DISABLED, State.READY_TO_SWITCH_ON,
                   State.SWITCHED_ON, State.FAULT, State.FAULT_REACTION_ACTIVE)
        states = [axis.state for axis in self.master.axes]
        if any(state not in stopped for state in states):
            return None
        return True, f'{verb}: {self._said(states)}' + self._coasting_note()

    def _coasting_note(self):
        """Say what of the drives' own reactions lets a slide coast or not hold ('' if none)."""
        notes = '; '.join(n for n in (self.master.quick_stop_no_hold,
                                      self.master.coasting_reactions) if n)
        return f'; {notes}' if notes else ''

    def _said(self, states):
        if len(set(states)) == 1:
            return f'both drives {states[0].value}'
        return ', '.join(f'{a.config.joint} {s.value}' for a, s in zip(self.master.axes, states))

    def _disabled(self, verb):
        """Both drives disabled at standstill (a drive in fault stays in fault)."""
        if self.master.stopping:
            return None
        states = [axis.state for axis in self.master.axes]
        if any(state not in (State.SWITCH_ON_DISABLED, State.FAULT) for state in states):
            return None
        return True, f'{verb}: {self._said(states)} (stopped under control, then disabled)'

    # -- the calls ----------------------------------------------------------------------------

    def _run_service(self, verb, command):
        """
        Start ``command`` (after autostart) on the cycle and wait until what it started is over.

        At most MAX_WAITING_CALLS wait at once (more are refused at once as busy), and the
        executor has threads for them and for the stops and the transitions besides.
        """
        timeout = self.values['service_timeout']
        with self._calls_lock:
            if len(self._calls) >= MAX_WAITING_CALLS:
                return False, (f'{verb}: busy: {_listed(self._calls)} waiting to be answered; '
                               f'call again once one has answered')
            self._calls.append(verb)
        try:
            if not self._started.wait(timeout):
                return False, (f'{verb}: not done within service_timeout {timeout} s: '
                               f'autostart is still configuring and activating the node')

            notes = []

            def start():
                refusal = self._refusal()
                if refusal:
                    return False, f'{verb}: {refusal}'
                accepted, message = command()
                if not accepted:
                    return False, message
                notes.append(message.split('; ', 1)[1] if '; ' in message else '')
                return self._until(verb, lambda: self._ready_for_motion(verb), timeout)

            success, said = self._ask(start, timeout, verb=verb)
            # What the start said beyond the verb (homing's frame shift) is in the answer too.
            note = notes[0] if notes else ''
            return success, f'{said} ({note})' if note and success else said
        finally:
            with self._calls_lock:
                self._calls.remove(verb)

    def _run_stop(self, verb, stop, done):
        """
        Run a stop (halt, enable false) ahead of everything, and answer at its standstill.

        Never waits behind autostart or another call. While MAX_WAITING_STOPS stops wait for
        standstill, one more still stops and answers at once that the stop is under way (it
        holds no thread).
        """
        with self._calls_lock:
            waits = self._stops_waiting < MAX_WAITING_STOPS
            self._stops_waiting += waits
        timeout = self.values['service_timeout']
        try:
            def start():
                result = stop()
                if isinstance(result, tuple):
                    return result
                if not waits:
                    return True, (f'{verb}: {result}; {MAX_WAITING_STOPS} other stop calls wait '
                                  f'for standstill')
                return self._until(verb, done, timeout)

            return self._ask(start, timeout, first=True, verb=verb)
        finally:
            with self._calls_lock:
                self._stops_waiting -= waits

    def _halt(self):
        """Quick-stop both axes now (on the cycle); return a message, or an answer tuple."""
        if self.master is None:
            return False, f'halt: {self._refusal()}'
        if not self._started.is_set() and not self._active:
            self._halt_at_start = True
            return True, ('halt: nothing to stop, the drives are disabled while being '
                          'configured; autostart will not enable them')
        if self._refusal():
            return True, f'halt: nothing to stop, the drives are disabled ({self._refusal()})'
        self._trajectory = None
        accepted, message = self.master.halt()
        if not accepted:
            return False, message
        self._halts += 1
        return 'quick stop commanded'

    def _disable(self):
        """Quick-stop, then disable at standstill (on the cycle): enable false."""
        if self.master is not None and not self._started.is_set() and not self._active:
            self._halt_at_start = True
            return True, ('disable: nothing to stop, the drives are disabled while being '
                          'configured; autostart will not enable them')
        refusal = self._refusal()
        if refusal:
            return False, f'disable: {refusal}'
        self._trajectory = None
        accepted, message = self.master.enable(False)
        return message if accepted else (False, message)

    def _home(self):
        """Home both axes; a call while homing runs waits for that homing."""
        if self.master.state is DriverState.HOMING:
            return True, 'homing'
        return self.master.home()

    def _on_enable(self, request, response):
        if request.data:
            call = (lambda: self._run_service('enable', lambda: self.master.enable(True)))
        else:
            call = (lambda: self._run_stop('disable', self._disable,
                                           lambda: self._disabled('disable')))
        response.success, response.message = self._answer(
            'enable' if request.data else 'disable', call)
        return response

    def _on_halt(self, request, response):
        response.success, response.message = self._answer(
            'halt', lambda: self._run_stop('halt', self._halt, lambda: self._halted('halt')))
        return response

    def _service(self, command, verb):
        def serve(request, response):
            response.success, response.message = self._answer(
                verb, lambda: self._run_service(verb, command))
            return response
        return serve

    def _answer(self, verb, call):
        """Run a service's call; log its answer; an error is an answer too, never lost."""
        try:
            success, message = call()
        except Exception as error:      # noqa: B902 - the client gets an answer, the log a trace
            self._log('error', f'{verb} failed (a bug: please report it): '
                               f'{traceback.format_exc().rstrip()}')
            success, message = False, f'{verb} failed: {type(error).__name__}: {error}'
        self._log_service(success, message)
        return success, message

    def _log_service(self, success, message):
        self._log('info' if success else 'warning', message)

    def _log(self, level, text):
        """Log a line without waiting for rclpy's logger (see logs.py): any thread may."""
        BACKGROUND.put(self.get_logger(), level, text, self.context)
