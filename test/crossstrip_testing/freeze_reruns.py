"""
A test that failed while the machine stood still runs once more (conftest's hooks).

When the host holds every CPU of this virtual machine for a fifth of a second or more (see
:mod:`crossstrip_testing.freezes`), the driver's supervision trips as it would on a lab PC that
froze: the test's premise, a computer that runs, did not hold. Such a test runs once more, and
the summary names it with the freeze and the first failure; a second failure fails the run. A
failure without a freeze of the machine is never run again: a stall of our own processes is a
defect to find.
"""

import os
import tempfile
import time

from _pytest.runner import runtestprotocol
from crossstrip_testing.freezes import FreezeProbe
import pytest

PROBE = pytest.StashKey()
_RERUNS = pytest.StashKey()


def pytest_configure(config):
    """Start the probe of machine freezes (one per run)."""
    handle, path = tempfile.mkstemp(prefix='crossstrip-freezes-', suffix='.txt')
    os.close(handle)
    config.stash[PROBE] = FreezeProbe(path)
    config.stash[_RERUNS] = []


def pytest_unconfigure(config):
    """Stop the probe."""
    if PROBE in config.stash:
        config.stash[PROBE].close()
        config.stash[PROBE].path.unlink(missing_ok=True)


def _first_line(report):
    text = str(report.longrepr) if report.longrepr is not None else ''
    lines = [line for line in text.splitlines() if line.startswith('E ')]
    return (lines[0][1:].strip() if lines else text.splitlines()[-1] if text else '')[:200]


def _whole_log(failed):
    """Return what a failed attempt said: its failure and every output it captured."""
    parts = []
    for report in failed:
        parts.append(f'--- {report.when}: {report.longreprtext}')
        parts += [f'--- {name}\n{text}' for name, text in report.sections]
    return '\n'.join(parts)


def pytest_runtest_protocol(item, nextitem):
    """Run a test, once more if it failed while the machine froze; report the last attempt."""
    item.ihook.pytest_runtest_logstart(nodeid=item.nodeid, location=item.location)
    probe = item.config.stash[PROBE]
    for attempt in (1, 2):
        start = time.monotonic()
        reports = runtestprotocol(item, nextitem=nextitem, log=False)
        failed = [report for report in reports if report.failed]
        if not failed or attempt == 2:
            break
        time.sleep(0.3)                   # window: the probe wakes every 10 ms, writes at once
        freezes = probe.during(start, time.monotonic())
        if not freezes:
            break
        item.config.stash[_RERUNS].append((item.nodeid, freezes, _first_line(failed[0]),
                                           _whole_log(failed)))
    for report in reports:
        item.ihook.pytest_runtest_logreport(report=report)
    item.ihook.pytest_runtest_logfinish(nodeid=item.nodeid, location=item.location)
    return True


def pytest_terminal_summary(terminalreporter, exitstatus, config):
    """Say what the probe saw; name every test that ran again, with the freeze and failure."""
    if PROBE in config.stash:
        terminalreporter.line(config.stash[PROBE].summary())
    reruns = config.stash.get(_RERUNS, [])
    if not reruns:
        return
    terminalreporter.section('run again after a machine freeze')
    for nodeid, freezes, failure, log in reruns:
        said = ', '.join(f'{seconds:.2f} s ({share:.0%} steal)' for _, seconds, share in freezes)
        terminalreporter.line(f'{nodeid}: the machine froze {said}; first failure: {failure}')
    # Every attempt's log is kept: the last one's in the report above, the first ones' here.
    for nodeid, _, _, log in reruns:
        terminalreporter.section(f'the first attempt of {nodeid}', sep='-')
        terminalreporter.line(log)
