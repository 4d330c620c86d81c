"""Parameters given to a node that it does not declare are found, with the nearest name."""

from crossstrip_ros.nodes.parameter_names import given_parameters, unknown_parameters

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


def test_the_nodes_own_sections_are_judged_and_wildcards_are_not(tmp_path):
    path = write(tmp_path, '/**:\n  ros__parameters:\n    length: 0.078\n    lenght: 1.0\n'
                           '/crossstrip_driver:\n  ros__parameters:\n    can_interfce: x\n'
                           'crossstrip_driver:\n  ros__parameters:\n    homing_method: 17\n'
                           '/**/crossstrip_driver:\n  ros__parameters:\n    any: 1\n'
                           'other_node:\n  ros__parameters:\n    whatever: 1\n')
    assert unknown_parameters(['exe', '--ros-args', '--params-file', path], [DRIVER]) == [
        ('crossstrip_driver', 'can_interfce', path, 'can_interface')]


def test_nested_namespaces_and_nested_names(tmp_path):
    path = write(tmp_path, 'lab:\n  crossstrip_driver:\n    ros__parameters:\n'
                           '      homing:\n        method: 17\n')
    node = ('crossstrip_driver', '/lab/crossstrip_driver', DRIVER[2])
    assert unknown_parameters(['exe', '--ros-args', '--params-file', path], [node]) == [
        ('crossstrip_driver', 'homing.method', path, 'homing_method')]
    # The same section does not name a node outside the namespace.
    assert unknown_parameters(['exe', '--ros-args', '--params-file', path], [DRIVER]) == []


def test_a_p_name_is_unknown_only_if_no_node_of_the_process_declares_it():
    argv = ['exe', '--ros-args', '-p', 'length:=0.08', '-p', 'homing_metod:=17',
            '-p', 'qos_overrides./tf.publisher.depth:=5']
    assert unknown_parameters(argv, [DRIVER, KINEMATICS]) == [
        ('crossstrip_driver', 'homing_metod', '-p', 'homing_method')]
