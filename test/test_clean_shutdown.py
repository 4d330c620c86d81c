"""A clean shutdown says what it did and nothing after: no log line fails to reach rosout."""

import signal
import time

from crossstrip_testing.processes import driver_on_hub, start_node, start_slide_sim, stop


def wait_for_line(process, words, timeout=30.0):
    """Read the process's stderr until a line has ``words``; return the lines read."""
    lines, deadline = [], time.monotonic() + timeout
    while time.monotonic() < deadline:
        line = process.stderr.readline()
        if not line:
            break
        lines.append(line)
        if words in line:
            return lines
    raise AssertionError(f'no line with {words!r} in {timeout} s: {lines}')


def test_sigint_ends_the_kinematics_and_the_driver_without_a_failed_log_line(hub):
    sim = start_slide_sim(hub.url)
    kinematics = start_node('kinematics')
    driver = driver_on_hub(hub.url)
    try:
        wait_for_line(driver, 'ready for motion')
        wait_for_line(kinematics, 'crossstrip_kinematics')
        outputs = {}
        for name, process in (('driver', driver), ('kinematics', kinematics)):
            assert stop(process, signal.SIGINT) == 0, name
            outputs[name] = process.stderr.read()
    finally:
        for process in (driver, kinematics, sim):
            stop(process)
    assert 'stopped: drives quick-stopped, disabled at standstill' in outputs['driver']
    assert 'crossstrip_kinematics.shutdown]: stopped' in outputs['kinematics']
    for name, text in outputs.items():
        assert 'Failed to publish log message to rosout' not in text, (name, text)
        assert 'Traceback' not in text, (name, text)
