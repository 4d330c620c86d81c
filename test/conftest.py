"""Test-session set-up: DDS on loopback and on a domain of its own; rigs that always close."""

import gc
import os
from pathlib import Path
import subprocess
import sys
import time
import uuid

from crossstrip_testing.isolation import claim_domain

# Before anything imports rclpy: Fast DDS must never discover beyond loopback, and parallel
# test runs on one machine (and the workers of one -n run) must not see each other's nodes:
# a domain of this process's own, claimed.
os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
os.environ['ROS_DOMAIN_ID'] = str(claim_domain())

from hypothesis import settings  # noqa: E402, I100
import pytest  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]

try:
    # The name alone would import: the source folder crossstrip_interfaces/ is a namespace.
    from crossstrip_interfaces.action import MoveTip  # noqa: E402, F401
except ImportError as missing:
    pytest.exit(f'crossstrip_interfaces is not on the path ({missing}): run `make test`, or '
                f'`make interfaces && source install/crossstrip_interfaces/share/'
                f'crossstrip_interfaces/package.bash` before pytest', returncode=4)

# A test that failed while the machine froze (the host ran none of its CPUs) runs once more.
# Imported after the check above: crossstrip_testing needs the interfaces.
from crossstrip_testing.freeze_reruns import pytest_configure, pytest_runtest_protocol, \
    pytest_terminal_summary, pytest_unconfigure  # noqa: E402, F401, I100 - this file's hooks

# The property tests draw the same examples every run (a run that fails, fails again); the
# cases that ever failed are kept as @example. HYPOTHESIS_PROFILE=explore draws afresh.
settings.register_profile('deterministic', derandomize=True, print_blob=True)
settings.register_profile('explore', derandomize=False, print_blob=True)
settings.load_profile(os.environ.get('HYPOTHESIS_PROFILE', 'deterministic'))


# The tiers (doc/tests-and-benchmarks.md), each a marker and a make target: unit -- no ROS graph,
# no thread that sleeps (run in parallel); stack -- the in-process rigs; lab -- separate
# processes on a loopback hub; study -- the benchmarks, the soak, the paper's experiment,
# calibrate, the colcon build and the README's walk. A test or its module may say its own; the
# rest are judged by the fixtures they use.
TIERS = ('unit', 'stack', 'lab', 'study')
_TIER_BY_FIXTURE = (('study', {'colcon_install'}), ('lab', {'hub'}),
                    ('stack', {'rig', 'context', 'channel'}))


def pytest_collection_modifyitems(config, items):
    """Give every test exactly one tier: its own mark, else the one its fixtures say."""
    for item in items:
        marked = [tier for tier in TIERS if item.get_closest_marker(tier)]
        if len(marked) > 1:
            raise pytest.UsageError(f'{item.nodeid} is marked {" and ".join(marked)}: one '
                                    f'tier only')
        if not marked:
            fixtures = set(item.fixturenames)
            tier = next((tier for tier, names in _TIER_BY_FIXTURE if names & fixtures),
                        'unit')
            item.add_marker(getattr(pytest.mark, tier))
        # The studies run on two workers (--dist loadgroup): the tests of the one colcon
        # build share a worker, so it is built once.
        if 'colcon_install' in item.fixturenames:
            item.add_marker(pytest.mark.xdist_group('colcon'))


def pytest_collection_finish(session):
    """
    Freeze what collection imported out of the garbage collector's reach (as our processes do).

    The in-process rigs (the system stack, the soak) run the driver's control cycle in this
    process: a full collection of every module the suite imported stops it, and beside busy
    processes such a stall once withheld the heartbeat long enough for the drives to fault.
    """
    gc.collect()
    gc.freeze()


@pytest.fixture(autouse=True)
def no_participant_left():
    """Fail a test that leaves a DDS participant behind in this process (its UDP sockets)."""
    from crossstrip_testing.sockets import udp_sockets
    before = udp_sockets()
    yield
    # A participant left alive keeps one of the few participant ids that localhost-only
    # discovery probes: a few of them and later processes stopped finding each other.
    # An rclpy object left in a reference cycle (an exception's traceback through a node's
    # frame, a callback's closure) keeps its rcl node -- and the participant -- until the
    # collector runs, when its allocations next count up to it: once seen in CI, 2 s after a
    # test of the whole stack. Garbage is freed here; what stays reachable is a leak.
    deadline = time.monotonic() + 2.0
    collected = False
    while udp_sockets() != before and time.monotonic() < deadline:
        if not collected:
            gc.collect()
            collected = True
        time.sleep(0.05)                    # pace: of checking, to a deadline
    left = sorted(set(udp_sockets()) - set(before))
    assert not left, f'the test left {len(left)} UDP sockets open (a DDS participant: a ' \
                     f'node, action or context not destroyed and still referenced): ports ' \
                     f'{[p for _, p in left]}'


@pytest.fixture(scope='module', autouse=True)
def module_ros_home(tmp_path_factory):
    """
    Give each module a ROS_HOME of its own, for the labs its tests share.

    A module's lab starts before any test's own ROS_HOME is set: without this its driver
    read and wrote ~/.ros, where a driver of an earlier run on the same hub port had left
    a record of an unclean stop, and the lab started not homed (CI, stop 45).
    """
    with pytest.MonkeyPatch.context() as patch:
        home = tmp_path_factory.mktemp('module_ros_home')
        patch.setenv('ROS_HOME', str(home))
        yield home


@pytest.fixture(autouse=True)
def ros_home(tmp_path, monkeypatch):
    """Give each test a ROS_HOME of its own: the drivers' session records never meet."""
    home = tmp_path / 'ros_home'
    home.mkdir()
    monkeypatch.setenv('ROS_HOME', str(home))
    return home


@pytest.fixture
def context():
    """Return an rclpy context of the test's own (shut down after)."""
    import rclpy

    made = rclpy.Context()
    rclpy.init(context=made)
    yield made
    rclpy.try_shutdown(context=made)


@pytest.fixture
def channel():
    """Return a virtual CAN channel name of this test's own; assert nothing leaks from it."""
    name = f'test-{uuid.uuid4().hex[:12]}'
    yield name
    from can.interfaces import virtual
    deadline = time.monotonic() + 2.0
    while name in virtual.channels and time.monotonic() < deadline:
        time.sleep(0.01)      # pace: of checking, to a deadline (buses close on their threads)
    assert name not in virtual.channels, 'a bus on the test channel was left open'


@pytest.fixture
def rig(channel):
    """Return a factory of Rigs on the test's channel (one at a time); close them after."""
    from crossstrip_testing import Rig
    made = []

    def make(stack='master', **kwargs):
        made.append(Rig(channel, stack, **kwargs))
        return made[-1]

    yield make
    for each in reversed(made):
        each.close()


@pytest.fixture(scope='session')
def colcon_install(tmp_path_factory):
    """Build the package with colcon into a fresh tree, once per run; return its install/."""
    base = tmp_path_factory.mktemp('colcon')
    colcon = Path(sys.executable).with_name('colcon')
    # As the Makefile builds: both packages, against the ROS wheels in this venv.
    venv = str(Path(sys.executable).parent.parent)
    env = dict(os.environ)
    for name in ('AMENT_PREFIX_PATH', 'CMAKE_PREFIX_PATH'):
        env[name] = os.pathsep.join(p for p in (venv, env.get(name, '')) if p)
    built = subprocess.run(
        [str(colcon), '--log-base', str(base / 'log'), 'build',
         '--base-paths', str(ROOT), str(ROOT / 'crossstrip_interfaces'),
         '--build-base', str(base / 'build'), '--install-base', str(base / 'install'),
         '--cmake-args', f'-DPython3_EXECUTABLE={sys.executable}', '-DBUILD_TESTING=OFF'],
        cwd=base, capture_output=True, text=True, timeout=900, env=env)
    assert built.returncode == 0, built.stdout + built.stderr
    return base / 'install'


@pytest.fixture
def hub():
    """Start a python-can-remote hub on loopback; yield it (``.url``)."""
    from crossstrip_testing.processes import Hub
    with Hub() as running:
        yield running
