"""
The parameter services' refusal of an undeclared name, in words that name it.

rclpy 7.1.6 answers ``ros2 param set /crossstrip_trajectory dither_cycels 3`` with "Invalid
access to undeclared parameter(s): []": its list of names is a generator already spent. The
node's set_parameters and set_parameters_atomically services keep rclpy's callbacks; a refusal
of that kind is reworded to name the parameter, the node and the nearest declared name.
"""

from crossstrip_ros.nodes.parameter_names import nearest_name
from rcl_interfaces.srv import SetParameters, SetParametersAtomically

UNDECLARED = 'Invalid access to undeclared parameter'


def name_undeclared_parameters(node):
    """Reword the node's parameter services' refusals of undeclared names (see the module)."""
    for service in node.services:
        if service.srv_type is SetParameters:
            service.callback = _each(node, service.callback)
        elif service.srv_type is SetParametersAtomically:
            service.callback = _atomic(node, service.callback)


def undeclared_reason(node, names):
    """Return the words for ``names`` the node does not declare ('' if it declares them all)."""
    declared = node.list_parameters([], 0).names
    unknown = [name for name in names if not node.has_parameter(name)]
    if not unknown:
        return ''
    hints = []
    for name in unknown:
        nearest = nearest_name(name, declared)
        hints.append(f'{name} is not a parameter of {node.get_name()}' +
                     (f'; did you mean {nearest}?' if nearest else ''))
    return '; '.join(hints) + ' (ros2 param list shows its parameters)'


def _each(node, callback):
    def set_parameters(request, response):
        response = callback(request, response)
        for parameter, result in zip(request.parameters, response.results):
            if not result.successful and result.reason.startswith(UNDECLARED):
                result.reason = undeclared_reason(node, [parameter.name]) or result.reason
        return response
    return set_parameters


def _atomic(node, callback):
    def set_parameters_atomically(request, response):
        response = callback(request, response)
        result = response.result
        if not result.successful and result.reason.startswith(UNDECLARED):
            result.reason = undeclared_reason(
                node, [parameter.name for parameter in request.parameters]) or result.reason
        return response
    return set_parameters_atomically
