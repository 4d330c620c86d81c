"""
What every executable's main() does: --help without ROS, then init, spin and a clean exit.

Bad parameters stop the node with one log line naming the parameter and exit status 2 (the
contract: no traceback).
"""

import sys

from rclpy.exceptions import ParameterException


def wants_help(argv):
    """Return True if --help or -h comes before any --ros-args."""
    args = argv[1:]
    if '--ros-args' in args:
        args = args[:args.index('--ros-args')]
    return '--help' in args or '-h' in args


def print_help(name, summary, specs, topics):
    """Print an executable's usage: what it runs, its parameters and its interfaces."""
    lines = [f'usage: {name} [--ros-args --params-file config/crossstrip.yaml] '
             f'[--ros-args -p name:=value ...]', '', summary, '', 'parameters:']
    lines += [spec.usage() for spec in specs]
    lines += ['', 'interfaces:'] + [f'  {topic}' for topic in topics]
    print('\n'.join(lines))


def run(node_factory, argv=None, name='node', summary='', specs=(), topics=()):
    """
    Run a node until Ctrl-C or SIGTERM; return the process exit status.

    ``node_factory()`` builds the node after rclpy.init (or an object whose ``nodes`` are
    several, with a ``close()``); it raises ValueError (or a ParameterException) for bad
    parameters, which ends the process with one error line.
    """
    import rclpy
    from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor

    argv = sys.argv if argv is None else argv
    if wants_help(argv):
        print_help(name, summary, specs, topics)
        return 0
    rclpy.init(args=argv)
    node = None
    status = 0
    try:
        node = node_factory()
        executor = SingleThreadedExecutor()
        for each in getattr(node, 'nodes', [node]):
            executor.add_node(each)
        executor.spin()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except (ValueError, ParameterException) as error:
        print(f'[{name}] error: {error}', file=sys.stderr)
        status = 2
    except StartupError as error:
        print(f'[{name}] error: {error}', file=sys.stderr)
        status = 1
    except Exception:               # noqa: B902 - only when SIGINT/SIGTERM already shut down
        # A signal shuts the context down under a running callback, whose publish then fails:
        # that is the shutdown we were asked for, not an error. Anything else is re-raised.
        if rclpy.ok():
            raise
    finally:
        if node is not None:
            node.close()
            for each in getattr(node, 'nodes', [node]):
                each.destroy_node()
        rclpy.try_shutdown()
    return status


class StartupError(Exception):
    """The node cannot start for a reason outside its parameters (e.g. no CAN interface)."""
