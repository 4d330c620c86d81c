"""
What every executable's main() does: --help without ROS, then init, spin and a clean exit.

Bad parameters stop the node with one log line naming the parameter and exit status 2 (the
contract: no traceback).
"""

import signal
import sys
import threading
import time

from crossstrip_ros.interpreter import freeze_garbage
from rclpy.exceptions import ParameterException

SPIN_PERIOD = 0.05        # s: how soon an executor spun in a thread of its own sees a stop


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
    from crossstrip_ros.nodes.parameters import UNKNOWN_PARAMETERS

    lines += [spec.usage() for spec in tuple(specs) + (UNKNOWN_PARAMETERS,)]
    lines += ['', 'interfaces:'] + [f'  {topic}' for topic in topics]
    print('\n'.join(lines))


class _RosLogHandler:
    """
    Forwards the package's Python log records to a ROS logger (timestamps, levels, rosout).

    Through the log thread (see logs.py): the records come from threads that must not wait,
    our heartbeat, the control cycle and canopen's receive thread among them.
    """

    def __init__(self, logger):
        import logging

        self.logger = logger
        self.handler = logging.Handler()
        self.handler.emit = self.emit

    def emit(self, record):
        import logging

        from crossstrip_ros.nodes.logs import BACKGROUND

        text = record.getMessage()
        if record.name.startswith('canopen'):
            # canopen logs what our own reports already say (an SDO timeout's abort, ...).
            level, text = 'debug', f'{record.name}: {text}'
        elif record.levelno >= logging.ERROR:
            level = 'error'
        elif record.levelno >= logging.WARNING:
            level = 'warning'
        elif record.levelno >= logging.INFO:
            level = 'info'
        else:
            level = 'debug'
        BACKGROUND.put(self.logger, level, text)


def route_python_logging(name):
    """Send the log records of crossstrip_ros and canopen to the ROS logger ``name``."""
    import logging

    import rclpy.logging

    bridge = _RosLogHandler(rclpy.logging.get_logger(name))
    for library in ('crossstrip_ros', 'canopen'):
        logger = logging.getLogger(library)
        logger.addHandler(bridge.handler)
        logger.setLevel(logging.DEBUG if library == 'canopen' else logging.INFO)
        logger.propagate = False


EXECUTOR_VARIABLE = 'CROSSSTRIP_ROS_EXECUTOR'


def single_threaded_executor(context=None):
    """
    Return the executor of the nodes that share one thread: rclpy's EventsExecutor.

    rclpy's SingleThreadedExecutor rebuilds its wait set from every timer, subscription,
    service and QoS event handler of its nodes at each wake (about 70 entities in the
    testbed's group, 190 wakes a second at 100 Hz joint states): measured, the idle testbed
    took 0.24 of a core on it, 0.14 on the EventsExecutor (C++, rclpy 7.1.4 and later).
    ``CROSSSTRIP_ROS_EXECUTOR=single`` in the environment takes the SingleThreadedExecutor.
    """
    import os

    from rclpy.executors import SingleThreadedExecutor

    choice = os.environ.get(EXECUTOR_VARIABLE, 'events')
    if choice == 'single':
        return SingleThreadedExecutor(context=context)
    if choice != 'events':
        raise StartupError(f'{EXECUTOR_VARIABLE}={choice!r}: expected events or single')
    import faulthandler

    import rclpy
    from rclpy.impl.implementation_singleton import rclpy_implementation

    # What rclpy.experimental.EventsExecutor() does, but its faulthandler.enable() needs a
    # sys.stderr with a file descriptor (not so under pytest's capture): the process's own.
    if sys.__stderr__ is not None:
        faulthandler.enable(file=sys.__stderr__)
    context = context or rclpy.get_default_context()
    executor = rclpy_implementation.EventsExecutor(context)
    context.on_shutdown(executor.wake)
    return executor


class Spinner:
    """
    Spin nodes as each needs: the driver on a multi-threaded executor, the rest on one thread.

    A node whose callbacks wait (``NEEDS_THREADS``, the driver: its lifecycle transitions wait
    for the drives) gets a multi-threaded executor of its own, in a thread, so that its
    services are answered while a transition waits (``InlineFirstExecutor``: its commands run
    in the executor's own thread). The others share a single-threaded
    executor: rclpy's multi-threaded one costs about twice the CPU per callback (measured: a
    200 Hz joint-state stream fell to about 100 Hz beside a client node on it), and the
    kinematics node runs a callback for every joint state.
    """

    def __init__(self, nodes, context=None):
        from crossstrip_ros.nodes.inline_executor import InlineFirstExecutor

        self.context = context
        threaded = [n for n in nodes if getattr(n, 'NEEDS_THREADS', False)]
        single = [n for n in nodes if n not in threaded]
        threads = max([getattr(n, 'EXECUTOR_THREADS', 3) for n in threaded] or [3])
        self.threaded = InlineFirstExecutor(num_threads=threads, context=context) \
            if threaded else None
        self.single = single_threaded_executor(context) if single else None
        for executor, group in ((self.threaded, threaded), (self.single, single)):
            for node in group:
                executor.add_node(node)
        self._nodes = list(nodes)
        self._threads = []              # (executor, thread) spinning apart
        self._stopped = False
        self.error = None

    def finished(self):
        """Return True once a node asked for the process to end (lifecycle shutdown)."""
        return any(getattr(node, 'finished', False) for node in self._nodes)

    def _spin_apart(self, executor):
        # spin_once in a loop, not spin(): shutdown() ends the loop and joins this thread
        # before it shuts the executor down (an executor shut down while it spins can fail on
        # its own guard condition, being destroyed: rclpy 7.1.6).
        import rclpy

        try:
            while not self._stopped and rclpy.ok(context=self.context):
                executor.spin_once(timeout_sec=SPIN_PERIOD)
        except Exception as error:      # noqa: B902 - handed to the main thread, raised there
            if not self._stopped:
                self.error = error

    def _start_apart(self, executor):
        import threading

        thread = threading.Thread(target=self._spin_apart, args=(executor,), daemon=True)
        self._threads.append((executor, thread))
        thread.start()

    def start(self):
        """Start the multi-threaded executor's thread (when there is a single one as well)."""
        if self.threaded is not None and self.single is not None and not self._threads:
            self._start_apart(self.threaded)

    def _raise_failures(self):
        if self.error is not None:
            raise self.error
        for node in self._nodes:
            # What a node's own threads found must end the process (the driver's cycle).
            failure = getattr(node, 'failure', None)
            if failure is not None:
                raise failure

    def spin_once(self, timeout_sec):
        """Spin the single-threaded executor once (the other runs in its thread)."""
        self.start()
        self._raise_failures()
        if self.single is not None:
            self.single.spin_once(timeout_sec=timeout_sec)
        else:
            self.threaded.spin_once(timeout_sec=timeout_sec)

    def spin(self):
        """
        Spin every executor in a thread of its own until ROS shuts down or a node finished.

        The calling (main) thread only waits, in short sleeps that a signal interrupts at
        once: each SIGINT or SIGTERM is handled as it comes (two Ctrl-C 20 ms apart are two,
        not one). Re-raises what stopped an executor or a node's own thread.
        """
        import rclpy

        running = [executor for executor, _ in self._threads]
        for executor in (self.threaded, self.single):
            if executor is not None and executor not in running:
                self._start_apart(executor)
        while rclpy.ok(context=self.context) and not self._stopped and not self.finished():
            self._raise_failures()
            time.sleep(0.02)
        if self.finished():
            time.sleep(0.3)             # the answer of the transition that finished it goes out
        self._raise_failures()

    def shutdown(self):
        """Shut the executors down (calls still waiting answered first); join the threads."""
        self._stopped = True
        for node in self._nodes:
            getattr(node, 'release_waiting', lambda: None)()
        for _, thread in self._threads:
            if thread is not threading.current_thread():
                thread.join(5.0)
        for executor in (self.threaded, self.single):
            if executor is not None:
                executor.shutdown()


def run(node_factory, argv=None, name='node', summary='', specs=(), topics=()):
    """
    Run a node until Ctrl-C or SIGTERM; return the process exit status.

    ``node_factory()`` builds the node after rclpy.init (or an object whose ``nodes`` are
    several, with a ``close()``); it raises ValueError (or a ParameterException) for bad
    parameters, which ends the process with one error line.
    """
    import rclpy
    from rclpy.executors import ExternalShutdownException

    argv = sys.argv if argv is None else argv
    if wants_help(argv):
        print_help(name, summary, specs, topics)
        return 0
    from rclpy.signals import SignalHandlerOptions

    # Our own SIGINT/SIGTERM handling: rclpy's would shut the context down at the signal, so
    # that every line of the controlled stop that follows (drives braking, disabled) failed to
    # reach rosout ('publisher's context is invalid'). Ours ends the spin; the stop runs with
    # ROS still up; the context is shut down last.
    from crossstrip_ros.nodes.parameter_names import params_file_problem, rcl_refusal
    from rclpy._rclpy_pybind11 import RCLError

    problem = params_file_problem(argv)
    if problem:
        print(f'[{name}] error: {problem}', file=sys.stderr)
        return 2
    try:
        rclpy.init(args=argv, signal_handler_options=SignalHandlerOptions.NO)
    except RCLError as error:          # what rcl refuses beyond YAML (its own line before)
        print(f'[{name}] error: {rcl_refusal(error)}', file=sys.stderr)
        return 2
    stop_on_signals(name)
    route_python_logging(name)
    node = spinner = None
    status = 0
    try:
        try:
            node = node_factory()
            check_parameter_names(argv, getattr(node, 'nodes', [node]))
        except (ValueError, ParameterException) as error:
            # Only the node's construction judges parameters: a ValueError later is a bug.
            print(f'[{name}] error: {error}', file=sys.stderr)
            return 2
        spinner = Spinner(getattr(node, 'nodes', [node]))
        freeze_garbage()
        spinner.spin()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except StartupError as error:
        print(f'[{name}] error: {error}', file=sys.stderr)
        status = 1
    except Exception:               # noqa: B902 - only when SIGINT/SIGTERM already shut down
        # A signal shuts the context down under a running callback, whose publish then fails:
        # that is the shutdown we were asked for, not an error. Anything else is re-raised.
        if rclpy.ok():
            raise
    finally:
        hold_signals(name)
        if spinner is not None:
            spinner.shutdown()
        if node is not None:
            node.close()
            for each in getattr(node, 'nodes', [node]):
                each.destroy_node()
        from crossstrip_ros.nodes.logs import BACKGROUND

        BACKGROUND.flush()
        rclpy.try_shutdown()
    return status


def check_parameter_names(argv, nodes):
    """
    Stop (ValueError) at a parameter given to a node that no node declares, or warn of it.

    Each node's ``unknown_parameters`` says which: 'error' (the default) or 'warn'.
    """
    from crossstrip_ros.nodes.parameter_names import describe, unknown_parameters

    by_name = {node.get_name(): node for node in nodes}
    modes = {}
    for node in nodes:
        mode = node.get_parameter('unknown_parameters').value \
            if node.has_parameter('unknown_parameters') else 'error'
        if mode not in ('error', 'warn'):
            raise ValueError(f'parameter unknown_parameters of {node.get_name()} must be '
                             f"'error' or 'warn', got {mode!r}")
        modes[node.get_name()] = mode
    declared = [(node.get_name(), node.get_fully_qualified_name(),
                 set(node.list_parameters([], 0).names)) for node in nodes]
    for unknown in unknown_parameters(argv, declared):
        if modes[unknown.node] == 'error':
            raise ValueError(describe(unknown))
        by_name[unknown.node].get_logger().warning(describe(unknown))


def stop_on_signals(name):
    """
    Make the first SIGINT or SIGTERM end the spin (KeyboardInterrupt in the main thread).

    Any later one is ignored, said once (as :func:`hold_signals` does): a second Ctrl-C coming
    before the stop has begun must not interrupt it either.
    """
    received = []

    def interrupt(signum, frame):
        received.append(signum)
        if len(received) == 1:
            raise KeyboardInterrupt(signal.Signals(signum).name)
        if len(received) == 2:
            print(f'[{name}] {signal.Signals(signum).name} ignored: already stopping',
                  file=sys.stderr)

    for signum in (signal.SIGINT, signal.SIGTERM):
        signal.signal(signum, interrupt)


def hold_signals(name):
    """
    Ignore SIGINT and SIGTERM from now on, saying so once: the process is stopping.

    A second Ctrl-C (a terminal's SIGINT to the group, then ros2 launch's own) must not cut the
    controlled stop of the drives short; that stop is bounded by its own deadline.
    """
    if threading.current_thread() is not threading.main_thread():
        return
    said = []

    def ignore(signum, frame):
        if not said:
            said.append(signum)
            print(f'[{name}] {signal.Signals(signum).name} ignored: already stopping',
                  file=sys.stderr)

    for signum in (signal.SIGINT, signal.SIGTERM):
        signal.signal(signum, ignore)


class StartupError(Exception):
    """The node cannot start for a reason outside its parameters (e.g. no CAN interface)."""
