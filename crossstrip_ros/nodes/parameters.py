"""Declaring ROS parameters with descriptors and ranges, and reading them back as one object."""

from crossstrip_ros.kinematics import CrossStripModel
from crossstrip_ros.nodes.undeclared_names import name_undeclared_parameters
from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor


class ParameterSpec:
    """One parameter: name, default, description and (optional) range; read-only by default."""

    def __init__(self, name, default, description, low=None, high=None, read_only=True):
        self.name = name
        self.default = default
        self.description = description
        self.low = low
        self.high = high
        self.read_only = read_only

    def descriptor(self):
        """Return the ParameterDescriptor, with a range where one is given."""
        descriptor = ParameterDescriptor(name=self.name, description=self.description,
                                         read_only=self.read_only)
        if self.low is not None:
            if isinstance(self.default, float):
                descriptor.floating_point_range = [FloatingPointRange(
                    from_value=float(self.low), to_value=float(self.high), step=0.0)]
            elif isinstance(self.default, int) and not isinstance(self.default, bool):
                descriptor.integer_range = [IntegerRange(
                    from_value=int(self.low), to_value=int(self.high), step=1)]
        return descriptor

    def usage(self):
        """Return one line for --help."""
        bounds = f' [{self.low} ... {self.high}]' if self.low is not None else ''
        settable = '' if self.read_only else ' (settable while running)'
        return f'  {self.name} (default {self.default!r}){bounds}{settable}: {self.description}'


def settable(name, default, description, low=None, high=None):
    """Return the spec of a parameter that may be set while the node runs."""
    return ParameterSpec(name, default, description, low, high, read_only=False)


def proposed(values, parameters):
    """Return the parameter values as they would be with ``parameters`` (rclpy Parameters) set."""
    return dict(values, **{p.name: p.value for p in parameters})


def refused(error):
    """Return the answer to a refused ``ros2 param set``: the reason (a ValueError's text)."""
    from rcl_interfaces.msg import SetParametersResult

    return SetParametersResult(successful=False, reason=str(error))


def accepted(logger, parameters, note=''):
    """Log the parameters set (one line) and return the answer to ``ros2 param set``."""
    from rcl_interfaces.msg import SetParametersResult

    logger.info('parameters set: ' + ', '.join(f'{p.name} = {p.value!r}' for p in parameters)
                + note)
    return SetParametersResult(successful=True)


# Declared by every node (declare_all), listed by every --help.
UNKNOWN_PARAMETERS = ParameterSpec(
    'unknown_parameters', 'error', "a parameter given to the node (-p, or the node's own "
    'section of a --params-file) that it does not declare, or one in a /** section that no '
    "crossstrip_ros node declares: 'error' stops the node naming it, 'warn' logs it (files "
    "shared with other packages' nodes)")


def declare_all(node, specs):
    """Declare every parameter on the node (and unknown_parameters); return name -> value."""
    values = {}
    for spec in tuple(specs) + (UNKNOWN_PARAMETERS,):
        values[spec.name] = node.declare_parameter(spec.name, spec.default,
                                                   spec.descriptor()).value
    name_undeclared_parameters(node)
    return values


# The robot, as every node that computes with the model declares it (the shared /** section).
ROBOT_PARAMETERS = (
    ParameterSpec('length', 0.078, 'centreline length L of the sheath (m)', 1e-4, 10.0),
    ParameterSpec('sheath_inner_diameter', 0.004, 'inner diameter d of the sheath (m)', 1e-5,
                  1.0),
    ParameterSpec('length_change', 0.0, 'calibration: centreline L + length_change * q1 (0: the '
                  "paper's constant length)", -10.0, 10.0),
    ParameterSpec('q1_offset', 0.0, 'calibration: the model uses q1 - q1_offset (m)', -0.1, 0.1),
    ParameterSpec('q2_offset', 0.0, 'calibration: the model uses q2 - q2_offset (m)', -0.1, 0.1),
    ParameterSpec('base_rotation', 0.0, 'calibration: the base turned by this angle in the '
                  'bending plane, from +z toward +x (rad)', -0.5, 0.5),
    ParameterSpec('friction_bias', 0.0, "calibration: section 2's share of the inserted strip "
                  "lags eq. 2's by this much after a dithered goal (m; 0: the paper's equal "
                  'curvatures)', -0.001, 0.001),
    ParameterSpec('contact_loss', 0.0, "calibration: the fraction of each section's curvature "
                  "lost at the crossover disc (0: the paper's arcs)", 0.0, 0.95),
    ParameterSpec('contact_length', 0.004, 'calibration: the arc length over which the '
                  'curvature lost at the disc recovers (m)', 0.001, 0.1),
)


def model_from(values):
    """Return the CrossStripModel of the ROBOT_PARAMETERS values."""
    return CrossStripModel(values['length'], values['sheath_inner_diameter'],
                           values['length_change'], values['q1_offset'], values['q2_offset'],
                           values['base_rotation'], values['friction_bias'],
                           values['contact_loss'], values['contact_length'])
