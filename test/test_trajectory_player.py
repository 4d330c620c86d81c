"""The driver's trajectory player without ROS: set-points by time, and late control cycles."""

from crossstrip_ros.driver.commands import TrajectoryPlayer
import pytest

# q1 from 0 to 10 mm in 1 s, then to 20 mm by 2 s (10 mm/s); q2 held at 30 mm for the first
# second (a point that leaves a joint out keeps it), then to 40 mm by 2 s.
PLAN = [(1.0, {'q1': 0.010}), (2.0, {'q1': 0.020, 'q2': 0.040})]
START = {'q1': 0.0, 'q2': 0.030}


def test_on_time_the_set_points_are_the_linear_path_led_by_the_lead():
    player = TrajectoryPlayer(PLAN, 100.0, START, lead=0.02, max_step=0.02)
    times = [100.0 + 0.01 * k for k in range(251)]
    points = [player.due(t) for t in times]
    # At 0.5 s (led by 20 ms: 0.52 s): q1 = 5.2 mm, q2 = 30 mm; at 1.52 s 15.2 and 35.2 mm.
    assert points[50]['q1'] == pytest.approx(0.0052)
    assert points[50]['q2'] == pytest.approx(0.030)
    assert points[150]['q1'] == pytest.approx(0.0152)
    assert points[150]['q2'] == pytest.approx(0.0352)
    # The last point once its time (less the lead) has come, then nothing more.
    assert points[198] == {'q1': 0.020, 'q2': 0.040}
    assert player.done and points[199] is None


def test_the_trail_of_a_profile_drive_is_led_by_u_u_over_2_deceleration():
    player = TrajectoryPlayer(PLAN, 0.0, START, decelerations={'q1': 0.5, 'q2': 0.5})
    point = player.due(1.5)
    # Both move at 10 mm/s there: 0.01^2 / (2 * 0.5) = 0.1 mm ahead of the path.
    assert point['q1'] == pytest.approx(0.015 + 1e-4)
    assert point['q2'] == pytest.approx(0.035 + 1e-4)
    # Held, q2 is not led.
    assert player.due(1.6) and TrajectoryPlayer(PLAN, 0.0, START, decelerations={
        'q1': 0.5, 'q2': 0.5}).due(0.5)['q2'] == 0.030


def test_a_late_cycle_slows_the_trajectory_instead_of_jumping():
    player = TrajectoryPlayer(PLAN, 0.0, START, max_step=0.02)
    for k in range(31):
        player.due(0.01 * k)                        # on time to 0.3 s: q1 at 3 mm
    stalled = player.due(0.65)                      # 350 ms late: the path goes on by 20 ms
    assert stalled['q1'] == pytest.approx(0.0032)
    assert player.due(0.66)['q1'] == pytest.approx(0.0033)    # then on, cycle by cycle
    # The rest plays at its own speed, the time lost not made up; it ends at the last point.
    now, points = 0.66, []
    while not player.done:
        now += 0.01
        points.append(player.due(now))
    assert points[-1] == {'q1': 0.020, 'q2': 0.040}
    assert now == pytest.approx(2.0 + 0.33, abs=0.011)       # 0.33 s late


def test_without_a_step_limit_a_late_cycle_jumps_to_the_clock():
    player = TrajectoryPlayer(PLAN, 0.0, START)
    player.due(0.3)
    assert player.due(0.65)['q1'] == pytest.approx(0.0065)


def test_a_trajectory_stamped_in_the_past_starts_from_its_beginning():
    # Its stamp says it began 0.3 s ago: the first sample is one step into it, not 0.3 s (the
    # set-points would jump 3 mm at once, each drive at its own profile speed).
    player = TrajectoryPlayer(PLAN, 99.7, START, max_step=0.02)
    assert player.due(100.0) == pytest.approx({'q1': 0.0002, 'q2': 0.030})
    assert player.due(100.01)['q1'] == pytest.approx(0.0003)


def test_a_trajectory_stamped_in_the_future_holds_where_it_starts_until_its_time():
    player = TrajectoryPlayer(PLAN, 100.5, START, max_step=0.02)
    assert all(player.due(100.0 + 0.01 * k) == START for k in range(51))    # to 100.5 s
    assert player.due(100.51)['q1'] == pytest.approx(0.0001)   # then on time: 10 ms in


def test_a_trajectory_that_ended_before_now_is_refused_one_still_running_is_not():
    from crossstrip_ros.driver.commands import ended_in_the_past

    assert ended_in_the_past(PLAN, 95.0, 100.0) == (
        'it ended 3.000 s ago (stamp 95.000 s, last point at 2 s; now 100.000 s): nothing '
        'moves')
    assert ended_in_the_past(PLAN, 98.5, 100.0) == ''          # ends at 100.5
    assert ended_in_the_past(PLAN, 0.0, 100.0) == ''           # no stamp: starts on receipt
