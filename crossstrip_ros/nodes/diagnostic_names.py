"""
The names of our DiagnosticStatus messages: the node's fully qualified name, then the part.

``crossstrip_driver: q1`` with no namespace, ``left/crossstrip_driver: q1`` in /left: two
robots whose ``diagnostics`` are remapped onto one global ``/diagnostics`` (where a
diagnostic_aggregator listens) stay apart, and a renamed node is named as it runs.
"""


def diagnostic_name(node, part=''):
    """Return the status name of ``part`` of ``node`` (the node alone when ``part`` is '')."""
    name = node.get_fully_qualified_name().lstrip('/')
    return f'{name}: {part}' if part else name
