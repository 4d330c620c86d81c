"""
The control cycle on its own thread, and our heartbeat tied to it.

A cycle that stops (a deadlock, a hung call) stops our heartbeat, and the drives' consumers
fault them as for a dead process; a step that raises is logged and the cycle goes on.
"""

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
    calls = []

    def step():
        calls.append(clock.now)
        if len(calls) <= 3:
            raise KeyError('bug')

    cycle = CycleThread(step, 0.01, clock=clock)
    with caplog.at_level(logging.ERROR, logger='crossstrip_ros.driver.cycle'):
        for _ in range(3):
            cycle.run_once()                      # three failures within REPEAT_EVERY
            clock.now += 1.0
        clock.now += 5.0
        cycle.run_once()                          # the fourth step succeeds
    assert len(calls) == 4 and cycle.runs == 4 and cycle.errors == 3
    assert cycle.last_error == "KeyError: 'bug'"
    assert cycle.last_run == clock.now
    lines = [record.getMessage() for record in caplog.records]
    assert len(lines) == 1            # the first with its traceback; the next two within 5 s
    assert 'Traceback' in lines[0] and "KeyError: 'bug'" in lines[0]


def test_the_cycle_runs_at_its_period_on_its_own_thread_and_stops():
    threads, times = set(), []

    def step():
        threads.add(threading.current_thread().name)
        times.append(time.monotonic())

    cycle = CycleThread(step, 0.01, name='test-cycle').start()
    deadline = time.monotonic() + 5.0
    while len(times) < 20 and time.monotonic() < deadline:
        time.sleep(0.01)
    cycle.stop()
    assert not cycle.running and threads == {'test-cycle'}
    count = len(times)
    time.sleep(0.05)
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


def test_a_stalled_cycle_stops_the_heartbeat_and_the_drives_fault(rig):
    setup = rig('driver').ready()
    master = setup.master
    release = threading.Event()
    step = master.step

    def stuck(now=None):
        release.wait(10.0)         # a deadlock in the cycle, with the lock held
        return step(now)

    beats = len(setup.recorder.snapshot(0x77F))
    stalled_at = time.monotonic()
    master.step = stuck
    try:
        # Withheld after cycle_stall_timeout; the drives fault after their consumer time.
        limit = master.cycle_stall_timeout + 0.3 + 1.0     # consumer 0.3 s, a busy margin
        deadline = stalled_at + limit
        while time.monotonic() < deadline and not all(
                drive.state in (State.FAULT, State.FAULT_REACTION_ACTIVE)
                for drive in setup.drives):
            time.sleep(0.01)
        faulted = time.monotonic() - stalled_at
        assert all(drive.state in (State.FAULT, State.FAULT_REACTION_ACTIVE)
                   for drive in setup.drives), [d.state for d in setup.drives]
        assert faulted > 0.3                       # not before the consumer time
        assert master.heartbeat.withheld > 0
        assert master.heartbeat.withholding.startswith('the control cycle has not run for')
        assert len(setup.recorder.snapshot(0x77F)) - beats <= 3     # at most a frame or two
    finally:
        master.step = step
        release.set()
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
