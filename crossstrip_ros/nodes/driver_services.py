"""
The driver node's services: each answers when what it started is over.

A service starts what it asks under the node's lock and waits on an :class:`Answer` that the
control cycle gives (``_answer_waiters``, at the condition or the deadline); at most
``MAX_WAITING_CALLS`` enable/home/recover and ``MAX_WAITING_HALTS`` halt calls wait at once, more
are refused as busy; ``halt`` never waits behind anything. At shutdown every waiting call is
answered at once. (rclpy 7.1.6's coroutines would hold no executor thread, but lose resumptions
of a future set from another thread: ros2/rclpy#1467.) :class:`Services` is a part of
:class:`DriverNode`.
"""

import threading
import time
import traceback

from crossstrip_ros.cia402.statemachine import State
from crossstrip_ros.driver.state import DriverState
from crossstrip_ros.nodes.driver_parameters import MAX_WAITING_CALLS, MAX_WAITING_HALTS
from crossstrip_ros.nodes.logs import BACKGROUND

STOPPING = 'the driver is stopping'     # the answer of every wait once release_waiting ran


class Answer:
    """A service call's (success, message), given by the control cycle, awaited by the call."""

    def __init__(self):
        self._given = threading.Event()
        self._result = None

    def give(self, result):
        """Set the answer (the first one counts)."""
        if not self._given.is_set():
            self._result = result
            self._given.set()

    def wait(self):
        """Wait for the answer (the cycle always gives one: at the latest at its deadline)."""
        self._given.wait()
        return self._result


def _listed(verbs):
    """Return 'recover', 'recover and home', 'home, recover and home'."""
    return verbs[0] if len(verbs) == 1 else ', '.join(verbs[:-1]) + ' and ' + verbs[-1]


class Services:
    """The services of the driver node (a part of DriverNode)."""

    def _wait(self, done, timeout):
        """Wait (lock held) for ``done()``'s (success, message), the timeout or the stop."""
        deadline = time.monotonic() + timeout
        while True:
            result = done()
            if result is not None:
                return result
            if self._stopping:             # a transition must not hold the process's exit
                return False, STOPPING
            remaining = deadline - time.monotonic()
            if remaining <= 0.0:
                return False, (f'not done within service_timeout {timeout} s: '
                               f'{self.master.reason}')
            self._stepped.wait(min(remaining, 0.5))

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
        no_hold = self.master.quick_stop_no_hold
        return True, f'{verb}: {self._said(states)}' + (f'; {no_hold}' if no_hold else '')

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

    def _run_service(self, verb, command):
        """
        Start ``command`` (after autostart) and wait until what it started is over.

        The wait is on an Answer the control cycle gives, in an executor thread: at most
        MAX_WAITING_CALLS wait at once (more are refused at once as busy), and the executor
        has threads for them and for halt and the transitions besides (EXECUTOR_THREADS).
        """
        timeout = self.values['service_timeout']
        with self._lock:
            if len(self._calls) >= MAX_WAITING_CALLS:
                return False, (f'{verb}: busy: {_listed(self._calls)} waiting to be answered; '
                               f'call again once one has answered')
            self._calls.append(verb)
        try:
            if not self._started.is_set():
                self._until(verb, lambda: (True, '') if self._started.is_set() else None,
                            timeout).wait()
            with self._lock:
                refusal = self._refusal()
                if refusal:
                    return False, f'{verb}: {refusal}'
                accepted, message = command()
                if not accepted:
                    return False, message
                done = (lambda: self._disabled(verb)) if verb == 'disable' else \
                    (lambda: self._ready_for_motion(verb))
                answer = self._until_locked(verb, done, timeout)
            success, said = answer.wait()
            # What the start said beyond the verb (homing's frame shift) is in the answer too.
            note = message.split('; ', 1)[1] if '; ' in message else ''
            return success, f'{said} ({note})' if note and success else said
        finally:
            with self._lock:
                self._calls.remove(verb)

    def _serve_halt(self):
        """
        Quick-stop both axes now, whatever else runs or waits; answer at standstill.

        Never waits behind autostart or another call: while autostart configures, the drives
        are disabled (nothing to stop), and autostart then leaves them so. While
        MAX_WAITING_HALTS halts wait for standstill, one more answers at once that the quick
        stop is under way (it holds no thread).
        """
        with self._lock:
            if self.master is None:
                return False, f'halt: {self._refusal()}'
            if not self._started.is_set() and not self._active:
                self._halt_at_start = True
                return True, ('halt: nothing to stop, the drives are disabled while being '
                              'configured; autostart will not enable them')
            if self._refusal():
                return True, (f'halt: nothing to stop, the drives are disabled '
                              f'({self._refusal()})')
            self._trajectory = None
            accepted, message = self.master.halt()
            if not accepted:
                return False, message
            self._halts += 1
            if self._halts_waiting >= MAX_WAITING_HALTS:
                return True, (f'halt: quick stop commanded; {self._halts_waiting} other halt '
                              f'calls wait for standstill')
            self._halts_waiting += 1
            answer = self._until_locked('halt', lambda: self._halted('halt'),
                                        self.values['service_timeout'])
        try:
            return answer.wait()
        finally:
            with self._lock:
                self._halts_waiting -= 1

    def _home(self):
        """Home both axes; a call while homing runs waits for that homing (lock held)."""
        if self.master.state is DriverState.HOMING:
            return True, 'homing'
        return self.master.home()

    def _until(self, verb, done, timeout):
        """Return the Answer of ``done()``'s first (success, message), or of the timeout's."""
        with self._lock:
            return self._until_locked(verb, done, timeout)

    def _until_locked(self, verb, done, timeout):
        answer = Answer()
        result = done()
        if result is None and self._stopping:
            result = False, f'{verb}: {STOPPING}'
        if result is not None:
            answer.give(result)
        else:
            self._waiters.append((done, time.monotonic() + timeout, verb, timeout, answer))
        return answer

    def _answer_waiters(self):
        """Resolve the waiting calls whose condition now holds or whose time is up (lock held)."""
        if not self._waiters:
            return
        now = time.monotonic()
        waiting = []
        for waiter in self._waiters:
            done, deadline, verb, timeout, answer = waiter
            try:
                result = done()
            except Exception as error:   # noqa: B902 - answered, logged, never lost
                self._log('error', f'{verb}: the wait failed (a bug: please report it): '
                                   f'{traceback.format_exc().rstrip()}')
                result = False, f'{verb} failed: {type(error).__name__}: {error}'
            if result is None and now >= deadline:
                reason = self.master.reason if self.master is not None else self._refusal()
                result = False, f'not done within service_timeout {timeout} s: {reason}'
            if result is None:
                waiting.append(waiter)
            else:
                answer.give(result)
        self._waiters = waiting

    def release_waiting(self):
        """
        Answer every waiting call and transition at once, and every call after: we stop.

        The process ends without waiting for their timeouts.
        """
        with self._lock:
            self._stopping = True
            waiting, self._waiters = self._waiters, []
            self._stepped.notify_all()
        for _, _, verb, _, answer in waiting:
            answer.give((False, f'{verb}: {STOPPING}'))

    def _on_enable(self, request, response):
        verb = 'enable' if request.data else 'disable'
        response.success, response.message = self._answer(
            verb, lambda: self._run_service(verb, lambda: self.master.enable(request.data)))
        return response

    def _on_halt(self, request, response):
        response.success, response.message = self._answer('halt', self._serve_halt)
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
