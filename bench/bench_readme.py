"""
The README's own figures, measured the way the README's example session makes them.

Each run starts the executables as the session does (``testbed --ros-args --params-file
config/crossstrip.yaml``, then ``send_goal``, ``calibrate``), as processes on this machine:

- the open-loop ``measured_error`` of ``send_goal 0.015 0.076`` from the homed pose (a fresh
  testbed per run: the physical robot, the tracker behind it);
- ``calibrate``'s time on the paper's grid (as goals, the default), and then the closed-loop
  ``measured_error`` and corrections of the same goal on the calibrated model.

FIGURES holds the form of each line; test/test_docs.py checks that every figure the README
quotes is one of them, and doc/tests-and-benchmarks.md names the run the README's come from.
Run: python bench/bench_readme.py [--runs 3] [--quick]   (--quick: one open-loop goal)
"""

import argparse
import os
from pathlib import Path
import re
import subprocess
import sys
import tempfile
import time

import _source_tree  # noqa: F401 - the package and test/ on sys.path
from crossstrip_testing.processes import environment, start_node, stop
from crossstrip_testing.verdicts import add_quick_option, detail, report

ROOT = Path(__file__).resolve().parents[1]
GOAL = ('0.015', '0.076')
READY_TIMEOUT = 90.0
# The README's figures, as this benchmark prints them ({} the measured value).
FIGURES = {
    'open_loop': 'README: send_goal 0.015 0.076 open loop on the physical robot: measured_error '
                 'mean {:.2f} mm',
    'calibrate': 'README: calibrate, the paper grid as goals: {:.1f} min',
    'closed_loop': 'README: the same goal in closed loop after calibrate: measured_error '
                   '{:.3f} mm, {} corrections',
}


def start_testbed(log, *extra):
    """Start the README's terminal 1 and wait for it to say ``activate: ready``."""
    process = start_node('testbed', '--params-file', str(ROOT / 'config' / 'crossstrip.yaml'),
                         *extra, stderr=log)
    deadline = time.monotonic() + READY_TIMEOUT
    while 'activate: ready' not in Path(log.name).read_text():
        if process.poll() is not None or time.monotonic() > deadline:
            stop(process)
            raise RuntimeError(f'the testbed did not get ready: {Path(log.name).read_text()}')
        time.sleep(0.1)                  # pace: of reading the log, to a deadline
    return process


def client(module, *arguments, timeout=600.0):
    """Run a client as the README's terminal 2 does; return (exit status, output, seconds)."""
    start = time.monotonic()
    done = subprocess.run([sys.executable, '-m', f'crossstrip_ros.clients.{module}',
                           *arguments], env=environment(), capture_output=True, text=True,
                          timeout=timeout)
    return done.returncode, done.stdout + done.stderr, time.monotonic() - start


def result_value(output, name):
    """Return the number ``name`` takes in send_goal's result line."""
    return float(re.findall(rf'\b{name} ([-+0-9.e]+|nan)', output)[-1])


def session_step(directory, name, testbed_arguments, module, *arguments):
    """
    Start terminal 1 (``testbed_arguments``), run one client in terminal 2, stop terminal 1.

    Return (its output, its seconds); RuntimeError if it did not exit 0.
    """
    with open(os.path.join(directory, f'testbed-{name}.log'), 'w') as log:
        testbed = start_testbed(log, *testbed_arguments)
        try:
            status, output, seconds = client(module, *arguments)
        finally:
            stop(testbed, timeout=30.0)
    if status != 0:
        raise RuntimeError(f'{name}: {module} exited {status}: {output[-2000:]}')
    return output, seconds


def open_loop(directory, runs):
    return [result_value(session_step(directory, f'open-{run}', (), 'send_goal', *GOAL)[0],
                         'measured_error') for run in range(runs)]


def calibrated(directory):
    csv, parameters = os.path.join(directory, 'c.csv'), os.path.join(directory, 'c.yaml')
    _, seconds = session_step(directory, 'calibrate', (), 'calibrate', '--out', csv, '--yaml',
                              parameters)
    output, _ = session_step(directory, 'closed', ('--params-file', parameters, '-p',
                                                   'closed_loop:=true'), 'send_goal', *GOAL)
    return seconds, result_value(output, 'measured_error'), int(result_value(output,
                                                                             'corrections'))


def main():
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('--runs', type=int, default=3, help='open-loop goals (default 3)')
    add_quick_option(parser)
    args = parser.parse_args()
    print(f'# the README example session, {time.strftime("%Y-%m-%d")}, '
          f'{os.cpu_count()} cores', flush=True)
    with tempfile.TemporaryDirectory() as directory:
        errors = open_loop(directory, 1 if args.quick else args.runs)
        mean = sum(errors) / len(errors)
        report(FIGURES['open_loop'].format(mean * 1e3), 'the README says about 0.8 mm: '
               '0.5-1.3 mm', 0.5e-3 <= mean <= 1.3e-3)
        detail('each run: ' + ', '.join(f'{e * 1e3:.2f} mm' for e in errors))
        if args.quick:
            return
        seconds, measured, corrections = calibrated(directory)
        report(FIGURES['calibrate'].format(seconds / 60.0), 'under 5 min', seconds <= 300.0)
        report(FIGURES['closed_loop'].format(measured * 1e3, corrections),
               "the README's 0.2 mm", measured <= 0.2e-3)


if __name__ == '__main__':
    main()
