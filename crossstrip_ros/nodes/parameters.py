"""Declaring ROS parameters with descriptors and ranges, and reading them back as one object."""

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
        return f'  {self.name} (default {self.default!r}){bounds}: {self.description}'


def declare_all(node, specs):
    """Declare every parameter on the node; return a dict name -> value."""
    values = {}
    for spec in specs:
        values[spec.name] = node.declare_parameter(spec.name, spec.default,
                                                   spec.descriptor()).value
    return values
