"""What the command-line clients share: their ROS arguments, and a node spinning beside them."""

from contextlib import contextmanager
import os
import sys


def split_ros_args(argv):
    """Return (our arguments, the ROS arguments from --ros-args on)."""
    argv = list(sys.argv[1:] if argv is None else argv)
    if '--ros-args' in argv:
        index = argv.index('--ros-args')
        return argv[:index], argv[index:]
    return argv, []


def check_ros_args(prog, ros_args):
    """Exit 2 with one line when a ``--params-file`` of ``ros_args`` cannot be read."""
    from crossstrip_ros.nodes.parameter_names import params_file_problem

    problem = params_file_problem([prog, *ros_args])
    if problem:
        print(f'{prog}: error: {problem}', file=sys.stderr)
        raise SystemExit(2)


@contextmanager
def client_node(name, ros_args=()):
    """
    Start rclpy and a node called ``name``, spinning in a thread; yield the node.

    DDS stays on loopback unless the environment says otherwise. Ctrl-C raises
    KeyboardInterrupt in the caller's thread (rclpy installs no signal handler), so a run can
    end cleanly with what it has.
    """
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.signals import SignalHandlerOptions

    from crossstrip_ros.clients.joints import spinning
    from crossstrip_ros.nodes.lifetime import destroy_actions

    context = rclpy.Context()
    rclpy.init(args=[name, *ros_args], context=context,
               signal_handler_options=SignalHandlerOptions.NO)
    node = rclpy.create_node(name, context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    try:
        with spinning(executor):
            yield node
    finally:
        executor.shutdown()
        destroy_actions(node)           # a client's move_tip action client, if it made one
        node.destroy_node()
        rclpy.try_shutdown(context=context)
