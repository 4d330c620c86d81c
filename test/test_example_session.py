"""
The README's example session (pip path) run as written, on a fresh colcon build.

The commands are read from the README's two shell blocks under "An example session" and run
line by line with bash, in a directory that holds the build's ``install/`` and the repository's
``config/`` (as the repository root does after ``make build``). Lines that start ``testbed`` are
terminal 1: each stops the testbed before it (SIGINT), starts its own and waits, as the README
says, for it to log ``activate: ready``; every other line is terminal 2 and runs to its end.
The one substitution: ``ROS_DOMAIN_ID=42`` becomes this run's domain, so parallel runs never
meet; and HOME is a directory of the run's own (calibrate writes under ~/.ros by default).
"""

import os
from pathlib import Path
import re
import signal
import subprocess
import time

import pytest

pytestmark = pytest.mark.study      # the tier (doc/tests-and-benchmarks.md)

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / 'README.md'

# Every command of the session, in order, as the README writes it (trailing comments aside),
# with what it must do: its exit status and a pattern its output must match. A README that
# changes the session changes this table with it.
EXPECTED = [
    ('source install/setup.bash', None, None),
    ('export PATH=$PWD/install/crossstrip_ros/lib/crossstrip_ros:$PATH', None, None),
    ('export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST ROS_DOMAIN_ID=42', None, None),
    ('testbed --ros-args --params-file config/crossstrip.yaml', 'terminal 1', None),
    ('send_goal 0.015 0.076', 0,
     r'accepted: .*\n(.*\n)*executing \(dithering, dither cycle 5\)\n(.*\n)*succeeded .*'
     r'measured_error'),
    ('send_goal 0.2 0.0', 1, r'rejected: unreachable'),
    ('calibrate', 0, r'calibrate: 28 configurations(.*\n)*.*<- chosen'),
    ('testbed --ros-args --params-file config/crossstrip.yaml --params-file '
     '~/.ros/crossstrip_ros/calibration.yaml -p closed_loop:=true', 'terminal 1', None),
    ('send_goal 0.015 0.076', 0, r'\(correcting, correction 1, dither cycle 5\)(.*\n)*succeeded'),
    ('teleop --vx -0.002 --seconds 1', 0, r'servo active(.*\n)*servo stopped by timeout'),
    # 3 s of joint states at 100 Hz, and the latched topics (the recent goals among them).
    ('record --out ~/.ros/crossstrip_ros/session.mcap --duration 3', 0,
     r'record: \S*/\.ros/crossstrip_ros/session\.mcap: [1-9][0-9]{2,} messages in '
     r'.*/joint_states [1-9][0-9]{2}'),
]
# The README's claim for the closed-loop goal: measured_error <= 0.2 mm.
CLOSED_LOOP_MEASURED_ERROR = 0.2e-3
# A testbed's start (boot, homing) takes seconds; on a busy machine more.
READY_TIMEOUT = 90.0


def session_commands():
    """Return the command lines of the README's example session (pip path), comments cut."""
    text = README.read_text().split('## An example session', 1)[1]
    text = text.split('With ROS 2 from apt', 1)[0]
    blocks = re.findall(r'```bash\n(.*?)```', text, re.S)
    assert len(blocks) == 2, 'the example session has two shell blocks'
    lines = []
    for block in blocks:
        for line in block.splitlines():
            # Comments in the session are always two or more spaces before '#'.
            command = re.split(r'\s{2,}#', line)[0].strip()
            if command:
                lines.append(command)
    return lines


def test_the_session_is_the_one_this_test_runs():
    assert session_commands() == [command for command, _, _ in EXPECTED]


class Session:
    """Bash lines in one working directory, with the prelude (source, exports) before each."""

    def __init__(self, workdir, domain):
        self.workdir = workdir
        self.domain = domain
        (workdir / 'home').mkdir()
        self.env = {k: v for k, v in os.environ.items() if k != 'ROS_HOME'}
        self.env['HOME'] = str(workdir / 'home')
        self.prelude = []
        self.terminal_1 = None

    def script(self, line):
        lines = self.prelude + [line]
        return '\n'.join(each.replace('ROS_DOMAIN_ID=42', f'ROS_DOMAIN_ID={self.domain}')
                         for each in lines)

    def run(self, line, timeout):
        return subprocess.run(['bash', '-c', self.script(line)], cwd=self.workdir,
                              capture_output=True, text=True, timeout=timeout, env=self.env)

    def start_terminal_1(self, line):
        self.stop_terminal_1()
        self.log = open(self.workdir / f'terminal-1-{time.monotonic_ns()}.log', 'w')
        self.terminal_1 = subprocess.Popen(['bash', '-c', self.script('exec ' + line)],
                                           cwd=self.workdir, env=self.env, stdout=self.log,
                                           stderr=subprocess.STDOUT)
        log = Path(self.log.name)
        deadline = time.monotonic() + READY_TIMEOUT
        while 'activate: ready' not in log.read_text():
            assert self.terminal_1.poll() is None, f'the testbed exited: {log.read_text()}'
            assert time.monotonic() < deadline, f'no "activate: ready" in {READY_TIMEOUT} s'
            time.sleep(0.1)                     # pace: of reading the log, to a deadline

    def stop_terminal_1(self):
        if self.terminal_1 is None:
            return
        if self.terminal_1.poll() is None:
            self.terminal_1.send_signal(signal.SIGINT)     # Ctrl-C in terminal 1
            try:
                self.terminal_1.wait(30)
            except subprocess.TimeoutExpired:
                self.terminal_1.kill()
                self.terminal_1.wait()
                raise AssertionError('the testbed did not stop on Ctrl-C within 30 s')
        self.log.close()
        code, self.terminal_1 = self.terminal_1.returncode, None
        assert code == 0, f'the testbed exited {code}: {Path(self.log.name).read_text()}'


@pytest.mark.slow
def test_example_session_runs_as_written(colcon_install, tmp_path):
    workdir = tmp_path / 'session'
    workdir.mkdir()
    (workdir / 'install').symlink_to(colcon_install, target_is_directory=True)
    (workdir / 'config').symlink_to(ROOT / 'config', target_is_directory=True)
    session = Session(workdir, os.environ['ROS_DOMAIN_ID'])
    outputs = []
    try:
        for command, expected_exit, pattern in EXPECTED:
            if expected_exit is None:
                session.prelude.append(command)
                continue
            if expected_exit == 'terminal 1':
                session.start_terminal_1(command)
                continue
            done = session.run(command, timeout=300)
            output = done.stdout + done.stderr
            outputs.append((command, output))
            assert done.returncode == expected_exit, f'{command}: exit {done.returncode}\n{output}'
            assert re.search(pattern, output), f'{command}: no {pattern!r} in\n{output}'
        session.stop_terminal_1()
    finally:
        if session.terminal_1 is not None and session.terminal_1.poll() is None:
            session.terminal_1.kill()
            session.terminal_1.wait()
    written = workdir / 'home' / '.ros' / 'crossstrip_ros'
    assert (written / 'calibration.csv').is_file() and (written / 'calibration.yaml').is_file()
    assert (written / 'session.mcap').stat().st_size > 10000
    # Nothing lands in the working directory (the repository root, for a README reader).
    assert sorted(p.name for p in workdir.iterdir() if not p.name.startswith('terminal-1')) \
        == ['config', 'home', 'install']
    closed_loop = [output for command, output in outputs if command == 'send_goal 0.015 0.076']
    last = closed_loop[-1].splitlines()[-1]                 # the closed-loop goal's result
    measured = float(re.search(r'measured_error ([-+0-9.e]+)', last).group(1))
    assert measured <= CLOSED_LOOP_MEASURED_ERROR, last
