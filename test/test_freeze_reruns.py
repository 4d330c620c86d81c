"""
The suite's rule for machine freezes, run in a pytest of its own.

A failure while the machine froze runs once more (and counts if it fails again); a failure
without a freeze is final; a stall of a process of ours is no freeze. The freezes are written
into the probe's record by hand: no test can make the host hold this machine's CPUs.
"""

import os
import signal
import subprocess
import sys
import time

from crossstrip_testing.freezes import FreezeProbe
import pytest

INNER_CONFTEST = """
from crossstrip_testing.freeze_reruns import pytest_configure, pytest_runtest_protocol, \\
    pytest_terminal_summary, pytest_unconfigure  # noqa: F401
"""

INNER_TESTS = """
import os
import time
from pathlib import Path

from crossstrip_testing.freeze_reruns import PROBE


def attempt(name):
    counter = Path(os.environ['COUNTS']) / name
    count = int(counter.read_text()) + 1 if counter.exists() else 1
    counter.write_text(str(count))
    return count


def freeze(request):
    with open(request.config.stash[PROBE].path, 'a') as record:
        record.write(f'{time.monotonic():.3f} 0.250 0.97\\n')
    time.sleep(0.3)                   # duration: the freeze is over before the next test


def test_fails_once_in_a_freeze(request):
    if attempt('once') == 1:
        freeze(request)
        assert False, 'tripped in the freeze'


def test_fails_without_a_freeze():
    attempt('plain')
    assert False, 'a defect of ours'


def test_fails_in_a_freeze_and_again(request):
    attempt('twice')
    freeze(request)
    assert False, 'fails every time'
"""


@pytest.mark.lab
def test_only_a_failure_in_a_machine_freeze_runs_again(tmp_path):
    inner = tmp_path / 'inner'
    inner.mkdir()
    (inner / 'conftest.py').write_text(INNER_CONFTEST)
    (inner / 'test_inner.py').write_text(INNER_TESTS)
    counts = tmp_path / 'counts'
    counts.mkdir()
    env = dict(os.environ, COUNTS=str(counts), PYTHONPATH=os.pathsep.join(sys.path))
    run = subprocess.run([sys.executable, '-m', 'pytest', '-q', '-p', 'no:cacheprovider',
                          '--rootdir', str(inner), str(inner)], cwd=inner, env=env,
                         capture_output=True, text=True, timeout=120)
    out = run.stdout
    assert run.returncode == 1, out + run.stderr
    assert '2 failed, 1 passed' in out, out
    assert {name: (counts / name).read_text() for name in ('once', 'plain', 'twice')} == \
        {'once': '2', 'plain': '1', 'twice': '2'}
    assert 'FAILED test_inner.py::test_fails_without_a_freeze' in out
    assert 'FAILED test_inner.py::test_fails_in_a_freeze_and_again' in out
    assert ('test_inner.py::test_fails_once_in_a_freeze: the machine froze 0.25 s (97% steal); '
            'first failure: AssertionError: tripped in the freeze') in out, out
    assert 'machine freezes: 3; ' in out, out          # the three written by hand
    # Every attempt's log is kept: the first attempt's failure is in the summary too.
    first = out.split('the first attempt of test_inner.py::test_fails_once_in_a_freeze', 1)
    assert len(first) == 2 and 'AssertionError: tripped in the freeze' in first[1], out


@pytest.mark.lab
def test_a_stalled_process_of_ours_is_no_freeze(tmp_path):
    probe = FreezeProbe(tmp_path / 'freezes.txt')
    try:
        time.sleep(0.2)                                   # duration: the probe runs
        os.kill(probe._process.pid, signal.SIGSTOP)       # stalled: late, but no steal
        start = time.monotonic()
        time.sleep(0.5)                                   # duration: the stall
        os.kill(probe._process.pid, signal.SIGCONT)
        deadline = time.monotonic() + 5.0
        while not probe.path.read_text() and time.monotonic() < deadline:
            time.sleep(0.02)                              # pace: of reading, to a deadline
        late = [float(line.split()[1]) for line in probe.path.read_text().splitlines()]
        assert late and max(late) > 0.4, late          # the probe saw its own stall ...
        assert probe.during(start - 1.0, time.monotonic()) == []    # ... and took it for none
        assert probe.summary().startswith(f'machine freezes: 0; {len(late)} wake-ups of the '
                                          f'probe at least 0.1 s late, the longest ')
    finally:
        probe.close()
