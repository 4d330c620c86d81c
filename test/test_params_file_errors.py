"""
A missing or malformed ``--params-file``: one line that says which and why, exit status 2.

Before, every executable printed rclpy's 16-line RCLError traceback and exited 1. Judged
before rclpy starts, so these run each executable's own main in this process.
"""

from crossstrip_ros.clients import calibrate, send_goal, teleop
from crossstrip_ros.demo import testbed
from crossstrip_ros.nodes import driver_node, kinematics_node, trajectory_node
from crossstrip_ros.nodes.parameter_names import params_file_problem, rcl_refusal
import pytest

NODES = {'driver': driver_node, 'kinematics': kinematics_node, 'trajectory': trajectory_node,
         'testbed': testbed}
CLIENTS = {'send_goal': (send_goal, ['0.01', '0.07']), 'calibrate': (calibrate, []),
           'teleop': (teleop, ['--vx', '0.001'])}


@pytest.fixture
def files(tmp_path):
    bad = tmp_path / 'bad.yaml'
    bad.write_text('crossstrip_driver:\n  ros__parameters:\n    can_channel: [vcan0\n')
    return {'missing': (str(tmp_path / 'none.yaml'), f'--params-file {tmp_path}/none.yaml: '
                        'no such file'),
            'malformed': (str(bad), f"--params-file {bad} is not YAML: expected ',' or "
                          "']', but got '<stream end>' at line 4, column 1")}


@pytest.mark.parametrize('kind', ['missing', 'malformed'])
@pytest.mark.parametrize('name', list(NODES))
def test_a_node_says_what_is_wrong_with_its_params_file_in_one_line(
        name, kind, files, capsys, monkeypatch):
    # The driver's and trajectory's mains set it: given back after the test.
    monkeypatch.setenv('FASTRTPS_DEFAULT_PROFILES_FILE', '')
    path, said = files[kind]
    assert NODES[name].main([name, '--ros-args', '--params-file', path]) == 2
    err = capsys.readouterr().err
    assert err.splitlines() == [f'[{name}] error: {said}'], err


@pytest.mark.parametrize('kind', ['missing', 'malformed'])
@pytest.mark.parametrize('name', list(CLIENTS))
def test_a_client_says_what_is_wrong_with_its_params_file_in_one_line(name, kind, files, capsys):
    module, arguments = CLIENTS[name]
    path, said = files[kind]
    with pytest.raises(SystemExit) as ended:
        module.main(arguments + ['--ros-args', '--params-file', path])
    assert ended.value.code == 2
    err = capsys.readouterr().err
    assert err.splitlines() == [f'{name}: error: {said}'], err


def test_a_readable_file_and_no_file_pass_and_a_flag_without_a_file_is_said(tmp_path):
    good = tmp_path / 'good.yaml'
    good.write_text('/**:\n  ros__parameters:\n    q1_limits: [-0.004, 0.004]\n')
    assert params_file_problem(['x', '--ros-args', '--params-file', str(good)]) == ''
    assert params_file_problem(['x', '--ros-args', '-p', 'a:=1']) == ''
    assert params_file_problem(['x', '--ros-args', '--params-file']) == \
        '--params-file needs a file name'


def test_rcls_own_refusal_loses_its_source_locations():
    error = RuntimeError("failed to initialize rcl: Couldn't parse params file: '--params-file"
                         " x.yaml'. Error: Sequences can only be values and not keys in params."
                         ' Error at line 1\n, at /project/src/parse.c:841, at /project/src/rcl/'
                         'arguments.c:415')
    assert rcl_refusal(error) == ("Couldn't parse params file: '--params-file x.yaml'. Error: "
                                  'Sequences can only be values and not keys in params. Error '
                                  'at line 1')
