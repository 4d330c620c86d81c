"""Telling a silent drive from a late master: the pure supervision rules and our senders."""

import threading

import can
from crossstrip_ros.driver.heartbeat import PeriodicSender
from crossstrip_ros.driver.supervision import AwakeClock, bus_clock_late, BusClock, frame_time, \
    LinkMonitor, ProgressWatch
import pytest


def test_awake_clock_counts_late_steps_as_late_only():
    clock = AwakeClock(late=0.05)
    for now in (0.0, 0.01, 0.02, 0.03):
        clock.tick(now)
    assert clock.awake == pytest.approx(0.03)
    assert clock.tick(0.33) == pytest.approx(0.3)         # paused 0.3 s: counted as 0.05
    assert clock.awake == pytest.approx(0.08)
    assert clock.longest_gap == pytest.approx(0.3)


def test_silence_is_judged_by_bus_time():
    link = LinkMonitor()
    link.heard(10.000, heartbeat=True)
    link.heard(10.005, feedback=True)
    # The master was away for 0.3 s; the frames that queued meanwhile are what it sees next.
    assert link.silence(10.005) == (pytest.approx(0.005), 0.0)
    link.heard(10.055, heartbeat=True)
    link.heard(10.300, feedback=True)
    assert link.silence(10.300) == (pytest.approx(0.245), 0.0)   # its heartbeat is late
    assert link.latest == 10.300


def test_the_bus_clock_cuts_a_gap_of_the_whole_bus_to_late():
    clock = BusClock(late=0.02)
    assert clock.at(10.0) == 10.0                 # starts at the first frame's bus time
    assert clock.at(10.005) == pytest.approx(10.005)
    assert clock.at(10.155) == pytest.approx(10.025)   # nobody spoke for 0.15 s: 0.02
    assert clock.at(10.160) == pytest.approx(10.030)
    # A frame stamped before the newest one (received after it) falls that far back, cut too.
    assert clock.at(10.158) == pytest.approx(10.028)
    assert clock.at(9.0) == pytest.approx(10.010)
    assert clock.at(10.161) == pytest.approx(10.031)   # the clock did not go back
    assert bus_clock_late(0.005) == 0.02 and bus_clock_late(0.001) == 0.01


def test_a_gap_of_the_whole_bus_makes_no_drive_silent_but_a_silent_drive_is_seen():
    """
    Two drives' TPDOs every 5 ms, then 0.15 s of nothing (their host or the hub not scheduled).

    The first frame after the gap is drive 1's: by raw bus time drive 2 has been silent for
    0.15 s at that instant, past a 0.1 s stale timeout. By the bus clock it has not; and when
    drive 2 then really stays silent while drive 1 talks, its silence grows by the bus time.
    """
    clock = BusClock(bus_clock_late(0.005))
    one, two = LinkMonitor(), LinkMonitor()
    t = 1.0
    for _ in range(20):
        one.heard(clock.at(t), feedback=True)
        two.heard(clock.at(t + 0.001), feedback=True)
        t += 0.005
    last_two = t - 0.005 + 0.001
    t += 0.15
    one.heard(clock.at(t), feedback=True)
    assert t - last_two > 0.1                         # what raw bus time would judge
    assert two.silence(one.latest)[1] < 0.03          # by the bus clock: no silence
    for _ in range(19):                               # drive 2 silent, drive 1 on schedule
        t += 0.005
        one.heard(clock.at(t), feedback=True)
    assert two.silence(one.latest)[1] == pytest.approx(0.02 + 19 * 0.005)
    assert two.silence(one.latest)[1] > 0.1


def test_a_restart_forgives_old_silence():
    link = LinkMonitor()
    link.heard(1.0, heartbeat=True, feedback=True)
    assert link.silence(5.0) == (4.0, 4.0)
    link.restart(5.0)
    assert link.silence(5.1) == (pytest.approx(0.1), pytest.approx(0.1))
    link.heard(5.05, feedback=True)
    assert link.silence(5.1) == (pytest.approx(0.1), pytest.approx(0.05))


def test_nothing_heard_yet_is_no_silence():
    assert LinkMonitor().silence(None) == (0.0, 0.0)
    assert LinkMonitor().silence(3.0) == (0.0, 0.0)


def test_sync_driven_feedback_counts_unanswered_syncs():
    link = LinkMonitor()
    link.heard(1.0, feedback=True, syncs=40)
    assert link.unanswered_syncs(40) == 0
    assert link.unanswered_syncs(65) == 25
    link.restart(2.0, syncs=70)
    assert link.unanswered_syncs(71) == 1


def test_frame_time_falls_back_to_arrival_without_a_timestamp():
    assert frame_time(123.5, 7.0) == 123.5
    assert frame_time(0.0, 7.0) == 7.0


class _Network:
    """Stands in for canopen.Network.send_message: records, or fails on demand."""

    def __init__(self):
        self.sent = []
        self.failures = 0
        self.fail = threading.Event()
        self.two_sent = threading.Event()
        self.three_failed = threading.Event()

    def send_message(self, can_id, data):
        if self.fail.is_set():
            self.failures += 1
            if self.failures >= 3:
                self.three_failed.set()
            raise can.CanOperationError('Cannot operate on a closed bus')
        self.sent.append((can_id, data))
        if len(self.sent) >= 2:
            self.two_sent.set()


@pytest.mark.stack
def test_our_heartbeat_survives_send_errors_and_says_so():
    network = _Network()
    sender = PeriodicSender(network, 0x77F, b'\x05', 0.005, 'heartbeat').start()
    try:
        assert network.two_sent.wait(2.0)
        network.fail.set()
        assert network.three_failed.wait(2.0)          # it keeps trying, counting failures
        assert sender.errors >= 3 and sender.running
        assert 'Cannot operate on a closed bus' in sender.last_error
        stalled = sender.age()
        network.two_sent.clear()
        network.sent.clear()
        network.fail.clear()
        assert network.two_sent.wait(2.0)              # and sends again once it can
        assert sender.age() < stalled + 0.1
    finally:
        sender.stop()
    assert not sender.running and sender.crashed == ''
    assert network.sent[0] == (0x77F, b'\x05')


def watch():
    # v = 0.01 m/s, a = d = 0.1 m/s^2, epsilon 5 um, slack 0.1 s:
    # move within sqrt(2 * 5e-6 / 0.1) + 0.1 = 0.11 s, approach within 0.11 + 0.1 = 0.21 s.
    return ProgressWatch(0.01, 0.1, 0.1, 5e-6, 0.1)


def test_progress_allowances_come_from_the_profile():
    progress = watch()
    assert progress.move_within == pytest.approx(0.11)
    assert progress.approach_within == pytest.approx(0.21)


def test_a_moving_slide_makes_progress_and_arrives():
    progress = watch()
    progress.set_point(0.002)
    for step in range(41):                             # 5 mm/s for 0.4 s: arrived
        progress.update(min(0.002, step * 0.005 * 0.01), step * 0.01)
        assert progress.stalled(step * 0.01) == ''
    assert progress.target is None


def test_a_jammed_slide_is_seen_within_its_allowance():
    progress = watch()
    progress.set_point(0.002)
    progress.update(0.0005, 1.0)
    for step in range(1, 12):
        progress.update(0.0005, 1.0 + step * 0.01)
    assert progress.stalled(1.10) == ''
    assert progress.stalled(1.12).startswith('it has not moved for 0.120 s (0.110 s allowed), '
                                             '1.500 mm from its set-point')


def test_a_slide_braking_for_a_new_set_point_behind_it_is_not_stalled():
    progress = watch()
    progress.set_point(0.004)
    progress.update(0.001, 0.0)
    progress.set_point(0.0)                            # behind the moving slide
    position, velocity = 0.001, 0.01
    for step in range(1, 30):                          # braking at 0.1 m/s^2 for 0.1 s
        velocity = max(velocity - 0.1 * 0.01, -0.01)
        position += velocity * 0.01
        progress.update(position, step * 0.01)
        assert progress.stalled(step * 0.01) == '', step


def test_a_slide_going_nowhere_near_its_set_point_is_stalled():
    progress = watch()
    progress.set_point(0.003)
    for step in range(40):                             # wobbles +/- 20 um, never closer
        progress.update(0.001 + (2e-5 if step % 2 else -2e-5), step * 0.01)
    assert progress.stalled(0.39).startswith('it has come no closer to its set-point')


class _Tpdo:
    """What canopen hands an axis's TPDO callback: statusword and position, stamped."""

    def __init__(self, statusword, position, timestamp):
        from crossstrip_ros.cia402 import objects as od

        self.data, self.length, self.timestamp = bytes(6), 48, timestamp
        self._raw = {od.STATUSWORD: statusword, od.POSITION_ACTUAL_VALUE: position}

    def __getitem__(self, index):
        class Entry:
            raw = self._raw[index]
        return Entry


def _jam_trips_after(channel, gaps):
    """Return the bus time from a jam to its 'no progress' trip, after ``gaps`` bus gaps."""
    import canopen
    from crossstrip_ros.cia402 import statemachine as sm
    from crossstrip_ros.cia402.statemachine import State
    from crossstrip_ros.driver.axis import Axis
    from crossstrip_ros.driver.boot import load_dictionary
    from crossstrip_ros.slide_sim import DEFAULT_EDS
    from crossstrip_testing import FAST_MASTER, slide_axes
    from crossstrip_ros.driver import MasterConfig

    config = slide_axes()[0]
    master = MasterConfig(axes=(config,), **FAST_MASTER)
    network = canopen.Network()
    network.connect(interface='virtual', channel=channel)
    try:
        clock = BusClock(bus_clock_late(master.feedback_period))
        axis = Axis(config, master, network, load_dictionary(DEFAULT_EDS, 1, 'q1'),
                    lambda: 0, clock)
        axis.operational, axis.power_target = True, State.OPERATION_ENABLED
        enabled = sm.STATE_BITS[State.OPERATION_ENABLED] | sm.SW_SET_POINT_ACKNOWLEDGE
        axis.supervision.progress.set_point(0.004)            # 4 mm to go
        t, position = 100.0, 0
        for k in range(60):                  # moving at 10 mm/s, a TPDO every 5 ms ...
            axis.inbox.on_tpdo(_Tpdo(enabled, position, t))
            position += 50
            t += 0.005 + (0.5 if k % 6 == 5 and k // 6 < gaps else 0.0)   # ... gaps of 0.5 s
        jammed = t
        while t < jammed + 5.0:              # held fast: the frames go on, the position not
            axis.inbox.on_tpdo(_Tpdo(enabled, position, t))
            axis.refresh()
            if (axis.supervise(axis.latest_frame) or '').startswith('no progress'):
                return t - jammed
            t += 0.005
        raise AssertionError('the jam never tripped')
    finally:
        network.disconnect()


def test_a_jam_after_ten_whole_bus_gaps_trips_as_fast_as_one_after_none(channel):
    # Silence, progress and stall on one clock (the bus's, whole-bus gaps cut): progress fed
    # raw bus time but judged on the cut clock tripped 10 x 0.48 s later after ten gaps.
    after_none, after_ten = _jam_trips_after(channel, 0), _jam_trips_after(channel, 10)
    assert after_none < 1.0
    assert after_ten == pytest.approx(after_none, abs=0.006)
