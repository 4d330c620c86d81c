"""A receive callback that raises is reported: counted, logged at ERROR with its traceback."""

import logging

from crossstrip_ros.driver import axis_inbox
from crossstrip_ros.driver.callbacks import CallbackGuard, REPEAT_EVERY
from crossstrip_ros.driver.state import DriverState


class Clock:
    def __init__(self):
        self.now = 0.0

    def __call__(self):
        return self.now


def test_the_first_failure_is_logged_with_its_traceback_later_ones_counted(caplog):
    clock = Clock()
    guard = CallbackGuard('q1', clock)

    def broken(frame):
        raise KeyError(frame)

    callback = guard.wrap('TPDO', broken)
    with caplog.at_level(logging.ERROR, logger='crossstrip_ros.driver.callbacks'):
        callback('a')                       # raises nothing: counted and logged
        for _ in range(50):
            clock.now += 0.01
            callback('b')
        clock.now += REPEAT_EVERY
        callback('c')
    assert guard.count == 52 and guard.last == "TPDO callback: KeyError: 'c'"
    lines = [r.getMessage() for r in caplog.records]
    assert len(lines) == 2
    assert lines[0].startswith('q1: TPDO callback failed') and 'Traceback' in lines[0] \
        and "KeyError: 'a'" in lines[0]
    assert lines[1] == ('q1: 52 receive callback failures so far; the last: TPDO callback: '
                        "KeyError: 'c'")


def test_a_failing_tpdo_callback_on_the_bus_shows_in_the_axis_and_the_log(rig, monkeypatch,
                                                                          caplog):
    real = axis_inbox.AxisInbox.on_tpdo
    calls = {'q1': 0, 'q2': 0}

    def sometimes_broken(self, pdo):
        calls[self.joint] += 1
        if self.joint == 'q2' and calls['q2'] == 40:
            raise ZeroDivisionError('injected')
        real(self, pdo)

    monkeypatch.setattr(axis_inbox.AxisInbox, 'on_tpdo', sometimes_broken)
    with caplog.at_level(logging.ERROR, logger='crossstrip_ros.driver.callbacks'):
        bench = rig('master')
        assert bench.until(lambda: bench.master.state is DriverState.READY, 10.0)
        assert bench.until(lambda: calls['q2'] > 60, 5.0)
    q1, q2 = bench.master.axes
    assert q1.callback_errors.count == 0
    assert q2.callback_errors.count == 1
    assert q2.callback_errors.last == 'TPDO callback: ZeroDivisionError: injected'
    assert any('q2: TPDO callback failed' in r.getMessage() and 'injected' in r.getMessage()
               for r in caplog.records)
    # The frames after it were taken as ever: the driver stays ready.
    assert bench.master.state is DriverState.READY
