"""
The launch file, checked statically (launch and launch_ros do not install from PyPI).

It must parse, name only executables the package installs, hand every node the params file,
and switch between the hardware set-up and the testbed.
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
    assert arguments == ['params_file', 'testbed']
    # Executables: string literals given to Node(executable=...) directly or via the loop.
    literals = {c.value for c in ast.walk(tree) if isinstance(c, ast.Constant)
                and isinstance(c.value, str)}
    nodes = calls(tree, 'Node')
    assert len(nodes) == 2
    named = {'driver', 'kinematics', 'trajectory', 'testbed'}
    assert named <= literals and named <= installed_executables()
    for node in nodes:
        parameters = keyword(node, 'parameters')
        assert isinstance(parameters, ast.List)
        assert [getattr(p, 'id', None) for p in parameters.elts] == ['params_file']
        assert keyword(node, 'condition') is not None
    assigned = {t.id: n.value for n in ast.walk(tree) if isinstance(n, ast.Assign)
                for t in n.targets if isinstance(t, ast.Name)}
    config = assigned['params_file']
    assert config.func.id == 'LaunchConfiguration' and config.args[0].value == 'params_file'


def test_default_params_file_is_the_shipped_one():
    text = LAUNCH.read_text()
    assert "FindPackageShare(PACKAGE), 'config'" in text and "'crossstrip.yaml'" in text
    assert (ROOT / 'config' / 'crossstrip.yaml').is_file()
