"""
The launch file, checked statically (launch and launch_ros do not install from PyPI).

It must parse, name only executables the package installs, hand every node the params file,
and switch between the hardware set-up, the simulated drives as processes and the testbed.
"""

import ast
from pathlib import Path
import re

ROOT = Path(__file__).resolve().parents[1]
LAUNCH = ROOT / 'launch' / 'crossstrip.launch.py'


def installed_executables():
    setup = (ROOT / 'setup.py').read_text()
    return set(re.findall(r"'(\w+) = crossstrip_ros[\w.]*:main'", setup))


def calls(tree, name):
    return [node for node in ast.walk(tree) if isinstance(node, ast.Call)
            and getattr(node.func, 'id', getattr(node.func, 'attr', None)) == name]


def keyword(call, name):
    return next((k.value for k in call.keywords if k.arg == name), None)


def test_launch_file_parses_and_defines_the_entry_point():
    tree = ast.parse(LAUNCH.read_text(), str(LAUNCH))
    functions = [n.name for n in tree.body if isinstance(n, ast.FunctionDef)]
    assert functions == ['generate_launch_description']
    compile(tree, str(LAUNCH), 'exec')


def test_every_node_is_an_installed_executable_with_the_params_file():
    tree = ast.parse(LAUNCH.read_text())
    arguments = [call.args[0].value for call in calls(tree, 'DeclareLaunchArgument')]
    assert arguments == ['params_file', 'testbed', 'sim', 'hub_port', 'namespace',
                         'frame_prefix', 'colorized_output']
    nodes = calls(tree, 'Node')
    executables = [keyword(node, 'executable').value for node in nodes]
    assert sorted(executables) == ['driver', 'driver', 'kinematics', 'slide_sim', 'testbed',
                                   'trajectory']
    assert set(executables) <= installed_executables()
    for node in nodes:
        assert keyword(node, 'condition') is not None
        if keyword(node, 'executable').value == 'slide_sim':
            continue
        parameters = keyword(node, 'parameters')
        assert isinstance(parameters, ast.List)
        assert getattr(parameters.elts[0], 'id', None) == 'params_file'
        # One robot's nodes in its namespace, its frames prefixed (two robots on one graph).
        assert getattr(keyword(node, 'namespace'), 'id', None) == 'namespace'
        if keyword(node, 'executable').value in ('kinematics', 'trajectory', 'testbed'):
            assert [getattr(e, 'id', None) for e in parameters.elts] == ['params_file', 'frames']
    assigned = {t.id: n.value for n in ast.walk(tree) if isinstance(n, ast.Assign)
                for t in n.targets if isinstance(t, ast.Name)}
    config = assigned['params_file']
    assert config.func.id == 'LaunchConfiguration' and config.args[0].value == 'params_file'


def test_no_ansi_colours_by_default_and_sim_runs_on_a_loopback_hub():
    text = LAUNCH.read_text()
    assert 'emulate_tty' not in text
    assert "SetEnvironmentVariable('RCUTILS_COLORIZED_OUTPUT'" in text
    assert "'colorized_output', default_value='0'" in text
    # The hub, the drives and the driver on it: loopback only.
    assert "'-m', 'can_remote', '-i', 'virtual'" in text and "'-H',\n             '127.0.0.1'" \
        in text
    assert "{'can_interface': 'remote', 'can_channel': hub_url}" in text
    assert "hub_url = ['ws://127.0.0.1:', hub_port, '/']" in text


def test_default_params_file_is_the_shipped_one():
    text = LAUNCH.read_text()
    assert "FindPackageShare(PACKAGE), 'config'" in text and "'crossstrip.yaml'" in text
    assert (ROOT / 'config' / 'crossstrip.yaml').is_file()


def test_slide_sim_accepts_the_ros_arguments_launch_appends():
    # launch_ros starts a Node action as `<executable> <arguments> --ros-args -r __node:=...`;
    # slide_sim starts no node and ignores them (here it then fails on the missing interface).
    import subprocess
    import sys
    from crossstrip_ros.testing.processes import environment
    done = subprocess.run(
        [sys.executable, '-m', 'crossstrip_ros.slide_sim.main', '--interface', 'socketcan',
         '--channel', 'nosuchcan0', '--ros-args', '-r', '__node:=slide_sim', '--params-file',
         str(ROOT / 'config' / 'crossstrip.yaml')],
        env=environment(), capture_output=True, text=True, timeout=60)
    assert 'unrecognized arguments' not in done.stderr
    assert done.returncode == 1 and "cannot open CAN interface 'socketcan'" in done.stderr, \
        done.stderr
