"""
The launch file (launch and launch_ros do not install from PyPI): statically, and as it runs.

It must parse, name only executables the package installs, hand every node the params file,
and switch between the hardware set-up, the simulated drives as processes and the testbed; the
``sim:=true`` set-up, each process started with the command line launch_ros gives it, reaches
a goal.
"""

import ast
from pathlib import Path
import re

import pytest

pytestmark = pytest.mark.study      # the tier (doc/tests-and-benchmarks.md)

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
    assert functions == ['lifecycle_events', 'generate_launch_description']
    compile(tree, str(LAUNCH), 'exec')


def test_every_node_is_an_installed_executable_with_the_params_file():
    tree = ast.parse(LAUNCH.read_text())
    arguments = [call.args[0].value for call in calls(tree, 'DeclareLaunchArgument')]
    assert arguments == ['params_file', 'testbed', 'sim', 'hub_port', 'namespace',
                         'frame_prefix', 'colorized_output', 'record', 'live_view',
                         'live_view_port', 'autostart', 'robot_description',
                         'use_ros2_control']
    # Ours; robot_state_publisher (the URDF's) is checked in the test after.
    nodes = [node for node in calls(tree, 'Node') + calls(tree, 'LifecycleNode')
             if getattr(keyword(node, 'package'), 'id', None) == 'PACKAGE']
    executables = [keyword(node, 'executable').value for node in nodes]
    assert sorted(executables) == ['driver', 'driver', 'kinematics', 'live_view', 'record',
                                   'slide_sim', 'testbed', 'trajectory']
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


def test_robot_description_publishes_the_urdf_rendered_by_xacro_under_frame_prefix():
    tree = ast.parse(LAUNCH.read_text())
    foreign = [node for node in calls(tree, 'Node')
               if getattr(keyword(node, 'package'), 'id', None) != 'PACKAGE']
    assert [(keyword(n, 'package').value, keyword(n, 'executable').value) for n in foreign] \
        == [('robot_state_publisher', 'robot_state_publisher')]
    publisher = foreign[0]
    assert getattr(keyword(publisher, 'namespace'), 'id', None) == 'namespace'
    assert ast.unparse(keyword(publisher, 'condition')) == \
        "IfCondition(LaunchConfiguration('robot_description'))"
    text = LAUNCH.read_text()
    # xacro of the installed file, the links under frame_prefix, the topics in the namespace.
    assert "'urdf',\n                                        'crossstrip.urdf.xacro'" in text
    assert "' prefix:=', LaunchConfiguration('frame_prefix'), ' namespace:=', namespace,\n" \
        "        ' use_ros2_control:=', LaunchConfiguration('use_ros2_control')]" in text
    assert (ROOT / 'urdf' / 'crossstrip.urdf.xacro').is_file()


def test_autostart_false_takes_the_driver_through_configure_then_activate_by_events():
    tree = ast.parse(LAUNCH.read_text())
    drivers = calls(tree, 'LifecycleNode')
    assert [keyword(n, 'executable').value for n in drivers] == ['driver', 'driver']
    for driver in drivers:
        assert keyword(driver, 'name').value == 'crossstrip_driver'
        given = [element for element in keyword(driver, 'parameters').elts
                 if isinstance(element, ast.Dict)]
        assert {k.value: getattr(v, 'id', None) for k, v in zip(given[0].keys,
                                                                given[0].values)}[
            'autostart'] == 'autostart'
    events = next(n for n in tree.body if isinstance(n, ast.FunctionDef)
                  and n.name == 'lifecycle_events')
    text = ast.unparse(events)
    # As the ros2/demos lifecycle launch: configure at once; at inactive, activate.
    handler = calls(events, 'OnStateTransition')
    assert len(handler) == 1 and keyword(handler[0], 'goal_state').value == 'inactive'
    assert ast.unparse(calls(handler[0], 'ChangeState')[0]) == (
        'ChangeState(lifecycle_node_matcher=matches_action(driver), '
        'transition_id=Transition.TRANSITION_ACTIVATE)')
    configure = [c for c in calls(events, 'ChangeState') if 'CONFIGURE' in ast.unparse(c)]
    assert len(configure) == 1
    assert text.count('condition=condition') == 2
    # Only with autostart:=false, for the set-up that runs.
    used = sorted(ast.unparse(c) for c in calls(tree, 'lifecycle_events'))
    assert used == ['lifecycle_events(driver, hardware_by_events)',
                    'lifecycle_events(sim_driver, simulated_by_events)']
    launch = LAUNCH.read_text()
    assert "DeclareLaunchArgument('autostart', default_value='true'" in launch
    assert launch.count('autostart, "\' != \'true\'"])') == 2


def test_no_ansi_colours_by_default_and_sim_runs_on_a_loopback_hub():
    text = LAUNCH.read_text()
    assert 'emulate_tty' not in text
    assert "SetEnvironmentVariable('RCUTILS_COLORIZED_OUTPUT'" in text
    assert "'colorized_output', default_value='0'" in text
    # The hub, the drives and the driver on it: loopback only.
    assert "'-m', 'crossstrip_ros.slide_sim.hub', '--channel', 'crossstrip'" in text
    from crossstrip_ros.slide_sim.hub import build_parser
    assert build_parser().parse_args([]).host == '127.0.0.1'
    sim_driver = next(node for node in calls(ast.parse(text), 'LifecycleNode')
                      if getattr(keyword(node, 'condition'), 'id', None) == 'simulated')
    given = next(e for e in keyword(sim_driver, 'parameters').elts if isinstance(e, ast.Dict))
    assert {k.value: ast.unparse(v) for k, v in zip(given.keys, given.values)} == {
        'can_interface': "'remote'", 'can_channel': 'hub_url', 'autostart': 'autostart'}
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
    from crossstrip_testing.processes import environment
    done = subprocess.run(
        [sys.executable, '-m', 'crossstrip_ros.slide_sim.main', '--interface', 'socketcan',
         '--channel', 'nosuchcan0', '--ros-args', '-r', '__node:=slide_sim', '--params-file',
         str(ROOT / 'config' / 'crossstrip.yaml')],
        env=environment(), capture_output=True, text=True, timeout=60)
    assert 'unrecognized arguments' not in done.stderr
    assert done.returncode == 1 and "cannot open CAN interface 'socketcan'" in done.stderr, \
        done.stderr


def launch_commands(prefix, values, conditions):
    """
    Return the command lines launch_ros would run for the Node actions under ``conditions``.

    launch_ros runs ``<prefix>/lib/<package>/<executable> <arguments> --ros-args -r
    __node:=<name> -r __ns:=<namespace> --params-file <file> ...`` (a dict of parameters goes
    in a file of its own; here as ``-p``). ``values`` gives what each name in the launch file
    evaluates to.
    """
    tree = ast.parse(LAUNCH.read_text())
    # The launch file's own constants (LINGER), as Python evaluates them.
    values = dict({target.id: node.value.value for node in tree.body
                   if isinstance(node, ast.Assign) and isinstance(node.value, ast.Constant)
                   for target in node.targets}, **values)
    commands = []
    for node in calls(tree, 'Node') + calls(tree, 'LifecycleNode'):
        condition = keyword(node, 'condition')
        if getattr(condition, 'id', None) not in conditions:
            continue
        command = [str(prefix / 'lib' / 'crossstrip_ros' / keyword(node, 'executable').value)]
        arguments = keyword(node, 'arguments')
        for element in arguments.elts if arguments is not None else []:
            command.append(element.value if isinstance(element, ast.Constant)
                           else values[element.id])
        command.append('--ros-args')
        if keyword(node, 'name') is not None:
            command += ['-r', f'__node:={keyword(node, "name").value}']
        if keyword(node, 'namespace') is not None:
            command += ['-r', f'__ns:=/{values[keyword(node, "namespace").id]}']
        parameters = keyword(node, 'parameters')
        for element in parameters.elts if parameters is not None else []:
            if isinstance(element, ast.Name) and element.id == 'params_file':
                command += ['--params-file', values['params_file']]
            else:
                given = values[element.id] if isinstance(element, ast.Name) else {
                    k.value: values[v.id] for k, v in zip(element.keys, element.values)
                    if isinstance(v, ast.Name)} | {
                    k.value: v.value for k, v in zip(element.keys, element.values)
                    if isinstance(v, ast.Constant)}
                for name, value in given.items():
                    command += ['-p', f'{name}:={value}']
        commands.append(command)
    return commands


@pytest.mark.slow
def test_sim_set_up_runs_as_launch_starts_it_and_reaches_a_goal(colcon_install, tmp_path):
    # What `ros2 launch crossstrip_ros crossstrip.launch.py sim:=true namespace:=sim_robot
    # frame_prefix:=sim_robot/` starts, each process with launch_ros' command line.
    import subprocess
    import time
    from crossstrip_testing.processes import Hub, sourced, stop
    env = dict(sourced(colcon_install), RCUTILS_COLORIZED_OUTPUT='0')
    prefix = colcon_install / 'crossstrip_ros'
    processes, logs = [], []
    with Hub() as hub:
        values = {'hub_url': hub.url, 'namespace': 'sim_robot', 'autostart': 'true',
                  'frames': {'base_frame': 'sim_robot/crossstrip_base'},
                  'params_file': str(prefix / 'share' / 'crossstrip_ros' / 'config' /
                                     'crossstrip.yaml')}
        commands = launch_commands(prefix, values, {'simulated', 'not_testbed'})
        assert sorted(Path(c[0]).name for c in commands) == ['driver', 'kinematics',
                                                             'slide_sim', 'trajectory']
        try:
            for number, command in enumerate(commands):
                logs.append(tmp_path / f'{number}-{Path(command[0]).name}.log')
                with open(logs[-1], 'w') as log:
                    processes.append(subprocess.Popen(command, env=env, cwd=tmp_path,
                                                      stdout=log, stderr=subprocess.STDOUT))
            # As a user does: goals once the driver says it is ready for motion.
            driver_log = next(log for log in logs if log.name.endswith('-driver.log'))
            deadline = time.monotonic() + 90.0
            while 'activate: ready' not in driver_log.read_text():
                assert time.monotonic() < deadline, [log.read_text() for log in logs]
                time.sleep(0.1)                 # pace: of reading the log, to a deadline
            done = subprocess.run(
                [str(prefix / 'lib' / 'crossstrip_ros' / 'send_goal'), '0.015', '0.076',
                 '--frame', 'sim_robot/crossstrip_base', '--ros-args', '-r', '__ns:=/sim_robot'],
                env=env, cwd=tmp_path, capture_output=True, text=True, timeout=180)
            running = [p.poll() is None for p in processes]
        finally:
            for process in processes:
                stop(process)
    errors = [log.read_text() for log in logs]
    assert 'unrecognized arguments' not in ''.join(errors)
    assert all(running), errors
    assert done.returncode == 0 and 'succeeded' in done.stdout, (done.stdout, done.stderr,
                                                                 errors)
