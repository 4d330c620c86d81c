"""
A node's end: destroyed where its construction fails, and with the actions made on it.

Both keep the DDS participant of the node's context from outliving the node. A participant
left alive holds one of the low participant ids that localhost-only discovery probes, and
enough of them stop later processes from finding each other.
"""

from contextlib import contextmanager


@contextmanager
def destroyed_if_it_fails(node):
    """
    Destroy ``node`` (its rcl node and everything made on it) if the block raises; re-raise.

    A half-built node is otherwise freed by whichever garbage collection comes next, in
    whatever thread, after its context may be shut down. With Fast DDS such a collection has
    hung a whole test run (seen here: the 425th node refused for a bad parameter, in the
    collector, for 15 minutes; rclpy's own tests met the same, ros2/rclpy#456).
    """
    try:
        yield node
    except BaseException:
        node.destroy_node()
        raise


def destroy_actions(node):
    """
    Destroy the action servers and clients made on ``node`` (before the node is destroyed).

    rclpy's ``destroy_node`` leaves them (waitables), and each keeps the rcl node in use, so
    the node and its context's participant stayed alive (measured: one participant more per
    test of the move_tip action, five UDP sockets each).
    """
    for waitable in list(node.waitables):
        destroy = getattr(waitable, 'destroy', None)
        if destroy is not None:
            destroy()
