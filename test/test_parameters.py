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


@pytest.mark.parametrize('node_name', sorted(NODES))
def test_a_node_refused_for_a_bad_parameter_is_destroyed_at_once(context, node_name):
    # Left to the garbage collector, a half-built node once hung the run for 15 minutes (a
    # collection in the middle of a later test's set-up); it must be destroyed where it fails.
    factory, specs = NODES[node_name]
    made = []

    class Recorded(factory):
        def __init__(self, **kwargs):
            made.append(self)
            super().__init__(**kwargs)

    bad = Parameter(specs[0].name, value=wrong_type(specs[0].default))
    with pytest.raises((ParameterException, ValueError)):
        Recorded(context=context, parameter_overrides=[bad])
    assert len(made) == 1
    assert list(made[0].publishers) == [] and list(made[0].timers) == []
