"""
How an observer of the robot's topics runs: ``record``, ``live_view``.

Until Ctrl-C, SIGTERM or its duration, its subscriptions on a client node of its own; the
options they share (``--topics``, ``--nice``) and their checks.
"""

from contextlib import contextmanager
import signal
import sys
import time

from crossstrip_ros.interpreter import OBSERVER_NICENESS
from crossstrip_ros.recording.topics import TOPICS


def add_observer_arguments(parser, what):
    """Add ``--topics`` (``what``: record, serve) and ``--nice`` to an observer's parser."""
    parser.add_argument('--topics', nargs='+', default=list(TOPICS), metavar='TOPIC',
                        help=f'the topics to {what} (default: all of the list below)')
    parser.add_argument('--nice', type=int, default=OBSERVER_NICENESS, metavar='N',
                        help="lower this process's CPU priority by N, 0 ... 19 (default "
                             f'{OBSERVER_NICENESS})')


def check_observer_arguments(parser, prog, args):
    """Exit with status 2 and the reason for an unknown topic or a niceness out of range."""
    unknown = [topic for topic in args.topics if topic not in TOPICS]
    if unknown:
        parser.exit(2, f'{prog}: error: unknown topics {unknown} (known: '
                       f'{", ".join(TOPICS)})\n')
    if not 0 <= args.nice <= 19:
        parser.exit(2, f'{prog}: error: --nice must be 0 ... 19, got {args.nice}\n')


@contextmanager
def ending_on_sigterm():
    """Make SIGTERM end the body as Ctrl-C does (KeyboardInterrupt); restore it after."""
    def ended(signum, frame):
        raise KeyboardInterrupt
    previous = signal.signal(signal.SIGTERM, ended)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


def observe(prog, name, ros_args, attach, said, duration=0.0):
    """
    Spin node ``name`` with ``attach(node)``'s subscriptions; return the exit status.

    ``said`` is printed once they are made; the main thread then only waits, for Ctrl-C,
    SIGTERM (under :func:`ending_on_sigterm`) or ``duration`` s (0: no end). A type whose
    definition is not installed ends it at once, exit status 1.
    """
    from crossstrip_ros.clients.ros import client_node
    from crossstrip_ros.recording.definitions import DefinitionError

    start = time.monotonic()
    try:
        with client_node(name, ros_args) as node:
            try:
                attach(node)
            except DefinitionError as error:
                print(f'{prog}: error: {error}', file=sys.stderr)
                return 1
            print(said, flush=True)
            while not duration or time.monotonic() - start < duration:
                time.sleep(0.1)     # pace: the main thread only waits (Ctrl-C comes here)
    except KeyboardInterrupt:
        pass
    return 0
