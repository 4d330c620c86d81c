"""A clean shutdown says what it did and nothing after: no log line fails to reach rosout."""

import signal
import threading

from crossstrip_testing.processes import driver_on_hub, start_node, start_slide_sim, stop
import pytest

pytestmark = pytest.mark.lab      # the tier (doc/tests-and-benchmarks.md)


class Log:
    """A process's stderr, read by a thread of its own (a read never holds the test up)."""

    def __init__(self, process):
        self.lines = []
        self.closed = False
        self._more = threading.Condition()
        threading.Thread(target=self._read, args=(process,), daemon=True).start()

    def _read(self, process):
        for line in process.stderr:
            with self._more:
                self.lines.append(line)
                self._more.notify_all()
        with self._more:
            self.closed = True              # the process ended: everything it said is here
            self._more.notify_all()

    def wait_for(self, words, timeout=30.0):
        """Wait until a line has ``words`` (the deadline fires: the reading is not ours)."""
        with self._more:
            if not self._more.wait_for(lambda: any(words in line for line in self.lines),
                                       timeout):
                raise AssertionError(f'no line with {words!r} in {timeout} s: {self.lines}')

    def text(self, timeout=10.0):
        """Return everything the process said, once its stderr has closed."""
        with self._more:
            assert self._more.wait_for(lambda: self.closed, timeout), 'stderr still open'
            return ''.join(self.lines)


def test_sigint_ends_the_kinematics_and_the_driver_without_a_failed_log_line(hub):
    sim = start_slide_sim(hub.url)
    kinematics = start_node('kinematics')
    driver = driver_on_hub(hub.url)
    logs = {'driver': Log(driver), 'kinematics': Log(kinematics)}
    try:
        logs['driver'].wait_for('ready for motion')
        logs['kinematics'].wait_for('crossstrip_kinematics')
        outputs = {}
        for name, process in (('driver', driver), ('kinematics', kinematics)):
            assert stop(process, signal.SIGINT) == 0, name
            outputs[name] = logs[name].text()
    finally:
        for process in (driver, kinematics, sim):
            stop(process)
    assert 'stopped: drives quick-stopped, disabled at standstill' in outputs['driver']
    assert 'crossstrip_kinematics.shutdown]: stopped' in outputs['kinematics']
    for name, text in outputs.items():
        assert 'Failed to publish log message to rosout' not in text, (name, text)
        assert 'Traceback' not in text, (name, text)
