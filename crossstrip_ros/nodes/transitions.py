"""
The lifecycle ChangeState service, made safe to call with any request.

rclpy 7.1.6 raises ``RCLError`` out of the ChangeState service for a transition that is not
valid from the current state (e.g. ``activate`` while active); nothing catches it, and the
executor -- and with it the driver -- dies. :func:`guard_change_state` puts a check in front
of rclpy's own callback: a transition that is not valid now, or one asked for while the node is
busy with a transition of its own (autostart), is refused with ``success = false`` and a
warning that names the current state and the valid transitions. Valid requests reach rclpy's
callback unchanged.
"""


def available(node):
    """Return [(id, label)] of the transitions valid from the node's current state."""
    return [(description[0], description[1])
            for description in node._state_machine.available_transitions]


def refusal(node, transition_id, label, busy=''):
    """Return why a ChangeState request cannot run now, or '' if it can."""
    state = node._state_machine.current_state[1]
    valid = available(node)
    names = ', '.join(name for _, name in valid) or 'none'
    if busy:
        return f'transition refused: {busy} (state {state})'
    if label:
        if label not in {name for _, name in valid}:
            return (f"transition '{label}' is not valid from state {state}; valid: {names}")
        return ''
    if transition_id not in {number for number, _ in valid}:
        return (f'transition {transition_id} is not valid from state {state}; valid: '
                f'{names}')
    return ''


def guard_change_state(node, busy=lambda: ''):
    """
    Put the check in front of the node's ChangeState callback.

    ``busy()`` returns why the node cannot take a transition now ('' when it can).
    """
    service = getattr(node, '_service_change_state', None)
    if service is None:             # the node has no communication interface
        return
    original = service.callback

    def change_state(request, response):
        reason = refusal(node, request.transition.id, request.transition.label, busy())
        if reason:
            node.get_logger().warning(reason)
            response.success = False
            return response
        return original(request, response)

    service.callback = change_state


def reported(transition):
    """
    Log what a transition callback raises, with its traceback, then let rclpy handle it.

    rclpy swallows an exception in a transition callback without a word and goes to
    errorprocessing (our ``on_error`` stops the drives and returns to unconfigured). This says
    what failed first, and leaves the reason on driver_state.
    """
    import functools
    import traceback

    @functools.wraps(transition)
    def run(node, state):
        try:
            return transition(node, state)
        except Exception as error:      # noqa: B902 - logged here, handled by rclpy
            name = transition.__name__.replace('on_', '')
            node.get_logger().error(f'{name} failed unexpectedly (a bug: please report it); '
                                    f'the drives are stopped:\n{traceback.format_exc()}')
            node.transition_error = f'{name} failed: {type(error).__name__}: {error}'
            raise
    return run
