"""
The control cycle on its own thread, and our heartbeat tied to it.

A cycle that stops (a deadlock, a hung call) stops our heartbeat, and the drives' consumers
fault them as for a dead process; a step that raises is logged and the cycle goes on.
"""

import contextlib
import logging
import threading
import time

from crossstrip_ros.cia402.statemachine import State
from crossstrip_ros.driver.cycle import CycleThread
from crossstrip_ros.driver.heartbeat import PeriodicSender
import pytest


class FakeClock:
    def __init__(self):
        self.now = 100.0

    def __call__(self):
        return self.now


class Network:
    def __init__(self):
        self.sent = []

    def send_message(self, can_id, data):
        self.sent.append((can_id, bytes(data)))


def test_a_step_that_raises_is_logged_with_its_traceback_and_the_cycle_goes_on(caplog):
    clock = FakeClock()
    calls, failures = [], []

    def step():
        calls.append(clock.now)
        if len(calls) in (1, 2, 4, 5):
            raise KeyError('bug')

    cycle = CycleThread(step, 0.01, clock=clock, on_failure=failures.append)
    with caplog.at_level(logging.ERROR, logger='crossstrip_ros.driver.cycle'):
        for _ in range(5):
            cycle.run_once()          # two failures, a step that completes, two failures
            clock.now += 1.0
        clock.now += 5.0
        cycle.run_once()                          # the sixth step succeeds
    assert len(calls) == 6 and cycle.runs == 6 and cycle.errors == 4
    assert cycle.last_error == "KeyError: 'bug'"
    assert cycle.last_run == clock.now
    assert failures == [] and cycle.failed == ''     # never CYCLE_FAILURES in a row
    lines = [record.getMessage() for record in caplog.records]
    assert len(lines) == 1            # the first with its traceback; the next three within 5 s
    assert 'Traceback' in lines[0] and "KeyError: 'bug'" in lines[0]


def test_three_steps_in_a_row_that_raise_fail_the_cycle_closed_once(caplog):
    from crossstrip_ros.driver.cycle import CYCLE_FAILURES

    clock = FakeClock()
    failures = []

    def step():
        raise ValueError('broken')

    cycle = CycleThread(step, 0.01, clock=clock, on_failure=failures.append)
    with caplog.at_level(logging.ERROR, logger='crossstrip_ros.driver.cycle'):
        for _ in range(CYCLE_FAILURES - 1):
            cycle.run_once()
        assert failures == []
        for _ in range(3):
            cycle.run_once()
    reason = (f'the control cycle failed {CYCLE_FAILURES} steps in a row (the last: '
              f'ValueError: broken)')
    assert CYCLE_FAILURES == 3 and failures == [reason] and cycle.failed == reason
    assert f'control-cycle: {reason}: failing closed' in caplog.text


@pytest.mark.stack
def test_the_cycle_runs_at_its_period_on_its_own_thread_and_stops():
    threads, times = set(), []

    def step():
        threads.add(threading.current_thread().name)
        times.append(time.monotonic())

    cycle = CycleThread(step, 0.01, name='test-cycle').start()
    deadline = time.monotonic() + 5.0
    while len(times) < 20 and time.monotonic() < deadline:
        time.sleep(0.01)                     # pace: of counting, to a deadline
    cycle.stop()
    assert not cycle.running and threads == {'test-cycle'}
    count = len(times)
    time.sleep(0.05)                         # window: no step after stop()
    assert len(times) == count                   # no step after stop()
    # On a fixed schedule: never more steps than periods passed (a stall is not made up in a
    # burst of steps).
    assert count - 1 <= (times[-1] - times[0]) / 0.01 + 1


def test_the_heartbeat_is_withheld_while_the_cycle_stalls_and_sent_again_after(caplog):
    network = Network()
    reasons = iter(['', 'the control cycle has not run for 0.200 s (limit 0.05 s)',
                    'the control cycle has not run for 0.220 s (limit 0.05 s)', '', '',
                    'the control cycle has not run for 0.060 s (limit 0.05 s)', ''])
    sender = PeriodicSender(network, 0x77F, b'\x05', 0.02, 'heartbeat',
                            withhold=lambda: next(reasons))
    with caplog.at_level(logging.WARNING, logger='crossstrip_ros.driver.heartbeat'):
        for _ in range(7):
            sender._send_one()
    assert network.sent == [(0x77F, b'\x05')] * 4          # the 1st, 4th, 5th and 7th
    assert sender.withheld == 3 and sender.withholding == ''
    lines = [(record.levelname, record.getMessage()) for record in caplog.records]
    then = 'the drives fault if it lasts their consumer time'
    assert lines == [('WARNING', 'heartbeat withheld: the control cycle has not run for 0.200 s '
                                 f'(limit 0.05 s); {then}'),
                     ('WARNING', 'heartbeat sent again after 2 withheld frames'),
                     ('WARNING', 'heartbeat withheld: the control cycle has not run for 0.060 s '
                                 f'(limit 0.05 s); {then}'),
                     ('WARNING', 'heartbeat sent again after 1 withheld frames')]


@contextlib.contextmanager
def hung_step(master):
    """Hold the master's next step (a deadlock in the cycle) until the block ends."""
    release = threading.Event()
    step = master.step

    def hung(now=None):
        release.wait(10.0)
        return step(now)

    master.step = hung
    try:
        yield
    finally:
        master.step = step
        release.set()


def test_a_stalled_cycle_stops_the_heartbeat_and_the_drives_fault(rig):
    setup = rig('driver').ready()
    master = setup.master
    beats = len(setup.recorder.snapshot(0x77F))
    stalled_at = time.monotonic()
    with hung_step(master):
        # Withheld after cycle_stall_timeout; the drives fault after their consumer time.
        limit = master.cycle_stall_timeout + 0.3 + 1.0     # consumer 0.3 s, a busy margin
        deadline = stalled_at + limit
        while time.monotonic() < deadline and not all(
                drive.state in (State.FAULT, State.FAULT_REACTION_ACTIVE)
                for drive in setup.drives):
            time.sleep(0.01)                 # pace: of watching, to a deadline
        faulted = time.monotonic() - stalled_at
        assert all(drive.state in (State.FAULT, State.FAULT_REACTION_ACTIVE)
                   for drive in setup.drives), [d.state for d in setup.drives]
        assert faulted > 0.3                       # not before the consumer time
        assert master.heartbeat.withheld > 0
        assert master.heartbeat.withholding.startswith('the control cycle has not run for')
        assert len(setup.recorder.snapshot(0x77F)) - beats <= 3     # at most a frame or two
    # The cycle runs again: the heartbeat goes out, and the driver reports the drives' fault.
    assert setup.until(lambda: master.state.value == 'fault', 3.0)
    assert 'EMCY 0x8130 life guard or heartbeat error' in master.reason
    assert setup.until(lambda: master.heartbeat.withholding == '', 1.0)


@pytest.mark.parametrize('rate, period, stall', [(100.0, 0.02, 0.05), (1000.0, 0.02, 0.04),
                                                 (2.0, 0.02, 2.5)])
def test_the_stall_limit_is_five_cycles_or_two_heartbeats(rate, period, stall):
    from crossstrip_ros.nodes.driver_parameters import cycle_stall_timeout
    assert cycle_stall_timeout({'state_rate': rate, 'heartbeat_period': period}) == \
        pytest.approx(stall)


def test_the_schedule_keeps_its_rate_and_shifts_after_a_late_call_instead_of_bursting():
    from crossstrip_ros.driver.schedule import run_on_schedule

    class Clock:
        now = 0.0

        def __call__(self):
            return self.now

    clock, calls = Clock(), []

    class Stop:
        def wait(self, timeout):            # waiting is time passing on the fake clock
            clock.now += timeout
            return len(calls) >= 6

    def action():
        calls.append(round(clock.now, 9))
        clock.now += 0.25 if len(calls) == 3 else 0.01    # the third call runs late

    run_on_schedule(Stop(), lambda: 0.1, action, clock)
    # 0, 0.1, 0.2 on time; the third overran to 0.45, so the fourth comes one period after
    # that (0.55), not at once to catch up 0.3 and 0.4 in a burst.
    assert calls == [0.0, 0.1, 0.2, 0.55, 0.65, 0.75]


def _latest_state(setup):
    states = setup.client.driver_states
    return (states[-1].message, {kv.key: kv.value for kv in states[-1].values}) \
        if states else (None, {})


def test_a_cycle_whose_steps_keep_raising_fails_closed(rig):
    from crossstrip_testing import call
    from std_srvs.srv import Trigger

    setup = rig('driver', parameters={'homing_method': 17, 'home_on_start': False}).ready()
    master = setup.master
    # A call that waits: homing on the limit switch, 50 mm away at 2 mm/s.
    home_client = setup.client.service(Trigger, 'crossstrip_driver/home')
    assert setup.until(home_client.service_is_ready, 5.0)
    homing = home_client.call_async(Trigger.Request())
    assert setup.until(lambda: master.state.value == 'homing', 5.0)
    beats = len(setup.recorder.snapshot(0x77F))

    def broken(now=None):
        raise RuntimeError('a bug in the step')

    failed_at = time.monotonic()
    master.step = broken
    # The waiting call is answered with the cause at once, not at its 60 s timeout.
    assert setup.until(homing.done, 2.0)
    answered = time.monotonic() - failed_at
    assert not homing.result().success
    assert 'the control cycle failed 3 steps in a row (the last: RuntimeError: a bug in the ' \
           'step)' in homing.result().message
    assert answered < 1.0, answered
    # driver_state says so; our heartbeat is withheld for good; the drives fault on their
    # consumer and brake on their fault reaction (set at configure), without a power cut.
    assert setup.until(lambda: _latest_state(setup)[0] == 'fault', 2.0)
    assert 'failed closed' in _latest_state(setup)[1]['reason'] or \
        'the control cycle failed 3 steps' in _latest_state(setup)[1]['reason']
    assert setup.until(lambda: all(d.state is State.FAULT for d in setup.drives), 3.0)
    assert len(setup.recorder.snapshot(0x77F)) - beats <= 6       # 20 ms beats for < 0.1 s
    assert all(d.power_cuts == [] for d in setup.drives)
    # Every later call is answered at once with the cause; recover cannot undo it.
    halt = call(setup, Trigger, 'crossstrip_driver/halt', Trigger.Request(), 2.0)
    assert not halt.success and 'the control cycle failed 3 steps' in halt.message
    recover = call(setup, Trigger, 'crossstrip_driver/recover', Trigger.Request(), 2.0)
    assert not recover.success and 'failed closed' in recover.message, recover.message


def test_a_call_to_a_hung_cycle_is_answered_by_its_deadline(rig):
    from crossstrip_testing import call
    from std_srvs.srv import Trigger

    setup = rig('driver').ready()
    with hung_step(setup.master):
        started = time.monotonic()
        answer = call(setup, Trigger, 'crossstrip_driver/halt', Trigger.Request(), 5.0)
        waited = time.monotonic() - started
        # Before: the call waited on an answer without a deadline (until shutdown).
        assert not answer.success and answer.message.startswith('halt: the control cycle did '
                                                                'not '), answer.message
        assert 'it hangs: our heartbeat is withheld' in answer.message, answer.message
        assert waited < 3.0, waited
