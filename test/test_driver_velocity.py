"""The driver's velocity estimate against frames stamped late, bunched and missing."""

from crossstrip_ros.driver.velocity import VELOCITY_SPAN, VelocityEstimate
import pytest

SPEED = 2000.0              # counts/s: 2 mm/s at 1 count per um
PERIOD = 0.005              # s between SYNC-driven TPDOs


def test_steady_frames_give_the_speed_and_a_gap_gives_the_mean_over_it():
    estimate = VelocityEstimate()
    assert estimate.velocity() == 0.0                     # nothing yet
    for k in range(20):
        estimate.add(k * PERIOD, SPEED * k * PERIOD)
    assert estimate.velocity() == pytest.approx(SPEED)
    # A drive silent for 0.2 s, then heard again at rest: the mean, not a stop or a spike.
    estimate.add(0.3, SPEED * 0.1)
    assert estimate.velocity() == pytest.approx(SPEED * 0.005 / 0.205)


def test_bunched_stamps_neither_read_as_a_stop_nor_as_a_spike():
    # A hub or gateway that stalls delivers frames in pairs: each pair's stamps 0.1 ms apart,
    # the next pair 9.9 ms later, while each frame's position was sampled 5 ms after the last.
    # Over two frames this read 0 and 100 mm/s for a slide moving 2 mm/s.
    estimate = VelocityEstimate()
    readings = []
    for k in range(40):
        stamp = (k // 2) * 2 * PERIOD + (k % 2) * 1e-4
        estimate.add(stamp, SPEED * k * PERIOD)
        if stamp >= VELOCITY_SPAN:
            readings.append(estimate.velocity())
    assert min(readings) > 0.6 * SPEED and max(readings) < 1.4 * SPEED


def test_a_slide_at_rest_reads_zero_within_the_span():
    estimate = VelocityEstimate()
    for k in range(10):
        estimate.add(k * PERIOD, 500.0 + SPEED * k * PERIOD)
    stop = 9 * PERIOD
    for k in range(10, 20):
        estimate.add(k * PERIOD, 500.0 + SPEED * stop)
        if k * PERIOD >= stop + VELOCITY_SPAN:
            assert estimate.velocity() == 0.0
