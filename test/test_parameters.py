"""Every parameter of every node, out of range and of the wrong type: one clear error."""

from crossstrip_ros.nodes import driver_node, kinematics_node, trajectory_node
import pytest
from rclpy.exceptions import ParameterException
from rclpy.parameter import Parameter

NODES = {'driver': (driver_node.DriverNode, driver_node.PARAMETERS),
         'kinematics': (kinematics_node.KinematicsNode, kinematics_node.PARAMETERS),
         'trajectory': (trajectory_node.TrajectoryNode, trajectory_node.PARAMETERS)}


def wrong_type(default):
    if isinstance(default, bool):
        return 'yes'
    if isinstance(default, (int, float)):
        return 'fast'
    if isinstance(default, str):
        return 42
    return 3.5                      # a scalar where a list is expected


CASES = []
for node_name, (_, specs) in NODES.items():
    for spec in specs:
        CASES.append((node_name, spec.name, wrong_type(spec.default), 'type'))
        if spec.high is not None:
            high = spec.high + (1 if isinstance(spec.default, int) else abs(spec.high) + 1.0)
            CASES.append((node_name, spec.name, type(spec.default)(high), 'range'))


@pytest.mark.parametrize('node_name, name, value, kind', CASES,
                         ids=[f'{n}-{p}-{k}' for n, p, _, k in CASES])
def test_bad_parameter_is_one_clear_error(context, node_name, name, value, kind):
    factory, _ = NODES[node_name]
    with pytest.raises((ParameterException, ValueError)) as error:
        node = factory(context=context, parameter_overrides=[Parameter(name, value=value)])
        node.close()
        node.destroy_node()
    text = str(error.value)
    assert name in text and '\n' not in text.strip()
