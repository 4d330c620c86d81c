"""A node whose construction raises is destroyed there, never left to the garbage collector."""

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
