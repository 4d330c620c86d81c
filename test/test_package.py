"""
The package as ROS sees it: a colcon build, the ament index, and what `ros2 run` would start.

`ros2 run crossstrip_ros EXE` looks the package prefix up in the ament index and runs
<prefix>/lib/crossstrip_ros/EXE; this test does exactly that after a real colcon build.
"""

from pathlib import Path
import subprocess
import sys

from catkin_pkg.package import parse_package
from crossstrip_testing.processes import sourced
import pytest

pytestmark = pytest.mark.study      # the tier (doc/tests-and-benchmarks.md)

ROOT = Path(__file__).resolve().parents[1]
# The executables the contract names (shared/CONTRACT.md), and our own additions.
CONTRACT_EXECUTABLES = {'driver', 'kinematics', 'trajectory', 'slide_sim', 'testbed',
                        'model_report', 'plot_workspace', 'calibrate', 'send_goal'}
EXTRA_EXECUTABLES = {'paper_experiment', 'teleop', 'record', 'session_report', 'can_decode',
                     'live_view'}


def test_package_xml_is_format_3_and_parses():
    package = parse_package(str(ROOT / 'package.xml'))
    assert package.package_format == 3
    assert package.name == 'crossstrip_ros'
    assert package.get_build_type() == 'ament_python'
    assert package.licenses == ['Apache-2.0']
    package.validate()


@pytest.fixture(scope='module')
def installed(colcon_install):
    """Return (prefix, environment) of the package built into a fresh tree (conftest)."""
    env = sourced(colcon_install)
    prefix = subprocess.run(
        [sys.executable, '-c', 'from ament_index_python.packages import get_package_prefix; '
                               'print(get_package_prefix("crossstrip_ros"))'],
        check=True, env=env, capture_output=True, text=True,
        cwd=colcon_install).stdout.strip()
    return Path(prefix), env


@pytest.mark.slow
def test_ament_index_registers_the_package(installed):
    prefix, _ = installed
    assert (prefix / 'share' / 'ament_index' / 'resource_index' / 'packages' /
            'crossstrip_ros').is_file()
    assert (prefix / 'share' / 'crossstrip_ros' / 'package.xml').is_file()
    assert (prefix / 'share' / 'crossstrip_ros' / 'config' / 'crossstrip.yaml').is_file()
    assert (prefix / 'share' / 'crossstrip_ros' / 'config' / 'slide_drive.eds').is_file()
    assert (prefix / 'share' / 'crossstrip_ros' / 'launch' / 'crossstrip.launch.py').is_file()


@pytest.mark.slow
def test_every_executable_answers_help_from_the_ament_index_path(installed):
    prefix, env = installed
    executables = {path.name for path in (prefix / 'lib' / 'crossstrip_ros').iterdir()}
    assert executables == CONTRACT_EXECUTABLES | EXTRA_EXECUTABLES
    for name in sorted(executables):
        done = subprocess.run([str(prefix / 'lib' / 'crossstrip_ros' / name), '--help'],
                              env=env, capture_output=True, text=True, timeout=60,
                              cwd=prefix)
        assert done.returncode == 0, f'{name} --help: {done.stderr}'
        assert f'usage: {name}' in done.stdout


@pytest.mark.slow
def test_installed_main_job_prints_the_grid(installed):
    prefix, env = installed
    done = subprocess.run([str(prefix / 'lib' / 'crossstrip_ros' / 'paper_experiment'),
                           '--model-only'],
                          env=env, capture_output=True, text=True, timeout=60, cwd=prefix)
    assert done.returncode == 0, done.stderr
    assert len(done.stdout.splitlines()) == 37


@pytest.mark.slow
def test_installed_driver_finds_the_shipped_eds(installed):
    # From an install, the default EDS comes from share/ through the ament index: the driver
    # loads it and gets as far as opening the (missing) CAN interface.
    prefix, env = installed
    done = subprocess.run([str(prefix / 'lib' / 'crossstrip_ros' / 'driver'), '--ros-args',
                           '-p', 'can_interface:=socketcan', '-p', 'can_channel:=nosuchcan0'],
                          env=env, capture_output=True, text=True, timeout=60, cwd=prefix)
    assert done.returncode == 1 and "cannot open CAN interface 'socketcan'" in done.stderr


# Python modules and the rosdep keys that provide them (the rest are ROS packages by name).
ROSDEP_KEYS = {'numpy': 'python3-numpy', 'can': 'python3-can', 'canopen': 'python3-canopen',
               'yaml': 'python3-yaml', 'scipy': 'python3-scipy',
               'matplotlib': 'python3-matplotlib'}
# Python modules with no rosdep key, and the pip package in requirements.in that provides each:
# python-can-remote serves the loopback hub (slide_sim.hub) and python-can's 'remote' interface;
# mcap writes the recordings (record), mcap-ros2-support encodes the CAN frames in them,
# foxglove-sdk serves live_view.
PIP_ONLY = {'can_remote': 'python-can-remote', 'mcap': 'mcap', 'mcap_ros2': 'mcap-ros2-support',
            'foxglove': 'foxglove-sdk'}


def imported_modules(folder):
    """Return the top-level modules every .py file under ``folder`` imports (nested too)."""
    import ast
    found = set()
    for path in folder.rglob('*.py'):
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            if isinstance(node, ast.Import):
                found |= {alias.name.split('.')[0] for alias in node.names}
            elif isinstance(node, ast.ImportFrom) and node.level == 0:
                found.add(node.module.split('.')[0])
    return found


def test_every_runtime_import_is_declared_in_package_xml():
    package = parse_package(str(ROOT / 'package.xml'))
    declared = {dependency.name for dependency in package.exec_depends}
    third_party = imported_modules(ROOT / 'crossstrip_ros') - set(sys.stdlib_module_names) - {
        'crossstrip_ros'}
    missing = {module for module in third_party - set(PIP_ONLY)
               if ROSDEP_KEYS.get(module, module) not in declared}
    assert missing == set()
    required = (ROOT / 'requirements.in').read_text().split()
    assert {PIP_ONLY[module] for module in third_party & set(PIP_ONLY)} <= set(required)
    launch = imported_modules(ROOT / 'launch') - set(sys.stdlib_module_names)
    assert launch <= declared


def test_test_support_is_not_part_of_the_installed_package():
    from setuptools import find_packages
    packages = find_packages(str(ROOT), exclude=['test', 'test.*'])
    assert not any('testing' in package for package in packages), packages
    assert 'crossstrip_testing' in imported_modules(ROOT / 'bench')
