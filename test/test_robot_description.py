"""urdf/crossstrip.urdf.xacro: rendered by xacro, parsed by urdfdom-py, held to the nodes."""

from pathlib import Path
import xml.etree.ElementTree as ElementTree

from crossstrip_ros.nodes import driver_parameters, trajectory_node
import pytest
from urdf_parser_py.urdf import URDF
import xacro
import yaml

ROOT = Path(__file__).resolve().parents[1]
XACRO = ROOT / 'urdf' / 'crossstrip.urdf.xacro'


def render(**arguments):
    """Return the URDF text xacro makes of the file with ``arguments`` (name -> str)."""
    return xacro.process_file(str(XACRO), mappings=arguments).toxml()


def default(specs, name):
    return next(spec.default for spec in specs if spec.name == name)


def joint_limits(robot):
    return {joint.name: (joint.type, tuple(joint.axis), joint.limit.lower, joint.limit.upper,
                         joint.limit.velocity) for joint in robot.joints}


def test_the_defaults_are_the_nodes_defaults():
    robot = URDF.from_xml_string(render())
    q1 = default(driver_parameters.PARAMETERS, 'q1_limits')
    q2 = default(driver_parameters.PARAMETERS, 'q2_limits')
    assert q1 == default(trajectory_node.PARAMETERS, 'q1_limits')
    assert q2 == default(trajectory_node.PARAMETERS, 'q2_limits')
    velocity = default(driver_parameters.PARAMETERS, 'profile_velocity')
    assert velocity[0] == velocity[1]
    assert joint_limits(robot) == {
        'q1': ('prismatic', (0.0, 0.0, 1.0), q1[0], q1[1], velocity[0]),
        'q2': ('prismatic', (0.0, 0.0, 1.0), q2[0], q2[1], velocity[0])}
    assert robot.get_root() == 'crossstrip_base'
    assert {link.name for link in robot.links} == {'crossstrip_base', 'q1_carriage',
                                                   'q2_carriage'}
    assert ElementTree.fromstring(render()).find('ros2_control') is None


def test_a_parameter_files_limits_render_as_given():
    section = yaml.safe_load((ROOT / 'config' / 'crossstrip.yaml').read_text())['/**'][
        'ros__parameters']
    (q1_min, q1_max), (q2_min, q2_max) = section['q1_limits'], section['q2_limits']
    robot = URDF.from_xml_string(render(q1_min=str(q1_min), q1_max=str(q1_max),
                                        q2_min=str(q2_min), q2_max=str(q2_max)))
    limits = joint_limits(robot)
    assert limits['q1'][2:4] == (q1_min, q1_max) and limits['q2'][2:4] == (q2_min, q2_max)
    # The contract's arguments: the limits as the parameter file writes them.
    robot = URDF.from_xml_string(render(q1_limits=str(section['q1_limits']),
                                        q2_limits='[0.021, 0.049]'))
    limits = joint_limits(robot)
    assert limits['q1'][2:4] == (q1_min, q1_max) and limits['q2'][2:4] == (0.021, 0.049)
    # And one that is not the shipped one.
    robot = URDF.from_xml_string(render(q1_min='-0.003', q2_max='0.045', velocity='0.004'))
    limits = joint_limits(robot)
    assert limits['q1'][2:] == (-0.003, 0.004, 0.004)
    assert limits['q2'][2:] == (0.02, 0.045, 0.004)


def test_every_argument_renders_and_the_ros2_control_block_names_our_topics():
    text = render(prefix='left/', namespace='left', q1_name='left_q1', q2_name='left_q2',
                  use_ros2_control='true')
    robot = URDF.from_xml_string(text)
    assert robot.get_root() == 'left/crossstrip_base'
    assert set(joint_limits(robot)) == {'left_q1', 'left_q2'}
    assert {joint.parent for joint in robot.joints} == {'left/crossstrip_base'}
    control = ElementTree.fromstring(text).find('ros2_control')
    assert control is not None and control.get('type') == 'system'
    hardware = control.find('hardware')
    assert hardware.findtext('plugin') == \
        'joint_state_topic_hardware_interface/JointStateTopicSystem'
    params = {p.get('name'): p.text for p in hardware.findall('param')}
    assert params == {'joint_commands_topic': '/left/joint_command',
                      'joint_states_topic': '/left/joint_states',
                      'trigger_joint_command_threshold': '-1'}
    joints = {joint.get('name'): joint for joint in control.findall('joint')}
    assert set(joints) == {'left_q1', 'left_q2'}
    command = joints['left_q1'].find('command_interface')
    assert command.get('name') == 'position'
    assert {p.get('name'): float(p.text) for p in command.findall('param')} == \
        {'min': -0.004, 'max': 0.004}
    assert [s.get('name') for s in joints['left_q2'].findall('state_interface')] == \
        ['position', 'velocity']
    # No namespace: the topics at the root, as our nodes publish them by default.
    params = {p.get('name'): p.text for p in ElementTree.fromstring(
        render(use_ros2_control='true')).find('ros2_control/hardware').findall('param')}
    assert params['joint_commands_topic'] == '/joint_command'
    assert params['joint_states_topic'] == '/joint_states'


def test_the_controllers_file_drives_the_urdfs_joints_on_position():
    config = yaml.safe_load((ROOT / 'config' / 'ros2_controllers.yaml').read_text())
    manager = config['controller_manager']['ros__parameters']
    assert manager['update_rate'] == default(driver_parameters.PARAMETERS, 'state_rate')
    assert 'joint_state_broadcaster' not in manager     # it would publish our joint_states
    controller = config['joint_trajectory_controller']['ros__parameters']
    robot = URDF.from_xml_string(render(use_ros2_control='true'))
    assert controller['joints'] == [joint.name for joint in robot.joints]
    assert controller['command_interfaces'] == ['position']


@pytest.mark.parametrize('arguments, message', [
    ({'use_ros2_control': 'maybe'}, 'maybe'),
])
def test_a_bad_argument_is_refused_by_xacro(arguments, message):
    with pytest.raises(Exception, match=message):
        render(**arguments)
