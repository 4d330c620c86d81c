"""Parameters given to a node that it does not declare are found, with the nearest name."""

from crossstrip_ros.nodes.parameter_names import describe, given_parameters, STACK, \
    stack_parameters, unknown_parameters

DRIVER = ('crossstrip_driver', '/crossstrip_driver', {'can_interface', 'can_channel',
                                                      'homing_method', 'unknown_parameters'})
KINEMATICS = ('crossstrip_kinematics', '/crossstrip_kinematics', {'length', 'base_frame'})


def write(tmp_path, text):
    path = tmp_path / 'params.yaml'
    path.write_text(text)
    return str(path)


def test_the_command_line_gives_p_names_and_files_of_every_ros_args_block():
    argv = ['exe', '--verbose', '--ros-args', '-p', 'a:=1', '--params-file', 'f.yaml', '--',
            '-p', 'not_ros:=1', '--ros-args', '--param', 'b:=[1, 2]', '-r', 'x:=y']
    assert given_parameters(argv) == (['a', 'b'], ['f.yaml'])


def test_the_nodes_own_sections_are_judged_by_the_node_and_wildcards_by_the_stack(tmp_path):
    path = write(tmp_path, '/**:\n  ros__parameters:\n    length: 0.078\n    lenght: 1.0\n'
                           '/crossstrip_driver:\n  ros__parameters:\n    can_interfce: x\n'
                           'crossstrip_driver:\n  ros__parameters:\n    homing_method: 17\n'
                           '/**/crossstrip_driver:\n  ros__parameters:\n    homing_metod: 1\n'
                           'other_node:\n  ros__parameters:\n    whatever: 1\n')
    stack = {'length', 'homing_method', 'can_interface', 'dither_cycles'}
    # length is no driver parameter, but the kinematics' (stack): a shared file passes it.
    assert unknown_parameters(['exe', '--ros-args', '--params-file', path], [DRIVER],
                              lambda: stack) == [
        ('crossstrip_driver', 'can_interfce', path, 'can_interface', 'crossstrip_driver'),
        ('crossstrip_driver', 'lenght', path, 'length', STACK),
        ('crossstrip_driver', 'homing_metod', path, 'homing_method', STACK)]


def test_a_misspelt_wildcard_name_says_it_is_no_parameter_of_the_stack(tmp_path):
    path = write(tmp_path, '/**:\n  ros__parameters:\n    dither_cycels: 3\n    length: 1\n')
    unknown, = unknown_parameters(['exe', '--ros-args', '--params-file', path], [DRIVER])
    assert describe(unknown) == (
        f'parameter dither_cycels ({path}, a /** section) is not a parameter of any '
        f'crossstrip_ros node; did you mean dither_cycles? (unknown_parameters:=warn only '
        f'warns, for files shared by several nodes)')


def test_the_stack_parameters_are_every_nodes_own_and_rclpys():
    from crossstrip_ros.nodes import driver_node, kinematics_node, tracker_node, \
        trajectory_node
    names = stack_parameters()
    for module in (driver_node, kinematics_node, tracker_node, trajectory_node):
        assert {spec.name for spec in module.PARAMETERS} <= names
    assert {'unknown_parameters', 'use_sim_time', 'length', 'can_interface',
            'dither_cycles', 'tracker_rate'} <= names and 'lenght' not in names


def test_the_stack_is_not_imported_when_the_process_knows_every_name(tmp_path):
    path = write(tmp_path, '/**:\n  ros__parameters:\n    length: 0.078\n')

    def stack():
        raise AssertionError('the stack was asked')
    assert unknown_parameters(['exe', '--ros-args', '--params-file', path], [KINEMATICS],
                              stack) == []


def test_nested_namespaces_and_nested_names(tmp_path):
    path = write(tmp_path, 'lab:\n  crossstrip_driver:\n    ros__parameters:\n'
                           '      homing:\n        method: 17\n')
    node = ('crossstrip_driver', '/lab/crossstrip_driver', DRIVER[2])
    assert unknown_parameters(['exe', '--ros-args', '--params-file', path], [node]) == [
        ('crossstrip_driver', 'homing.method', path, 'homing_method', 'crossstrip_driver')]
    # The same section does not name a node outside the namespace.
    assert unknown_parameters(['exe', '--ros-args', '--params-file', path], [DRIVER]) == []


def test_a_p_name_is_unknown_only_if_no_node_of_the_process_declares_it():
    argv = ['exe', '--ros-args', '-p', 'length:=0.08', '-p', 'homing_metod:=17',
            '-p', 'qos_overrides./tf.publisher.depth:=5']
    assert unknown_parameters(argv, [DRIVER, KINEMATICS]) == [
        ('crossstrip_driver', 'homing_metod', '-p', 'homing_method', 'crossstrip_driver')]
