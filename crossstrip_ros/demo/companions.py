"""
What the testbed can start beside itself: ``record`` and ``live_view``, as processes.

    testbed --record session.mcap --live-view [--live-view-port 8765] [--ros-args ...]

Processes of their own, not nodes in the testbed's: they take nothing from its control cycle
(the GIL, its executor). Each runs in a session of its own, so a terminal's Ctrl-C reaches
the testbed alone; the testbed ends them after its own stop (the record keeps the drives'
shutdown), with SIGINT, and the kernel sends them SIGTERM if the testbed dies (SIGKILL
included): either way the recording's file is ended cleanly. A namespace the testbed is given
(``-r __ns:=/robot``) is theirs too, and a CAN log it is given (``-p can_log:=bus.log``)
goes into the recording (``record --can-log``).
"""

import argparse
import ctypes
import signal
import subprocess
import sys

from crossstrip_ros.nodes.parameter_names import ros_arguments

PR_SET_PDEATHSIG = 1                # linux/prctl.h
STOP_WAIT = 10.0                    # s a companion may take to end its file before SIGKILL


def parser():
    """Return the parser of the testbed's own options (before any --ros-args)."""
    options = argparse.ArgumentParser(prog='testbed', add_help=False)
    options.add_argument('--record', metavar='FILE.mcap', default='',
                         help='record the session into this MCAP file (the record executable)')
    options.add_argument('--live-view', action='store_true',
                         help='serve the topics to Foxglove (the live_view executable)')
    options.add_argument('--live-view-port', type=int, default=8765, metavar='PORT',
                         help="live_view's port on 127.0.0.1 (default 8765)")
    return options


USAGE = ('testbed options (before --ros-args): --record FILE.mcap records the session '
         '(record); --live-view serves it to Foxglove on ws://127.0.0.1:8765 (live_view; '
         '--live-view-port PORT)')


def split_options(argv):
    """Return (options, argv without them): the testbed's own options, the rest for ROS."""
    program, args = argv[0], list(argv[1:])
    ros = args.index('--ros-args') if '--ros-args' in args else len(args)
    options, rest = parser().parse_known_args(args[:ros])
    return options, [program, *rest, *args[ros:]]


def _flagged(argv, flags, prefix):
    """Return the values after ``flags`` in argv's ROS arguments that start with ``prefix``."""
    tokens = ros_arguments(argv)
    return [value for flag, value in zip(tokens, tokens[1:])
            if flag in flags and value.startswith(prefix)]


def _namespace_remaps(argv):
    """Return the ``-r __ns:=...`` of argv's ROS arguments, for the companions."""
    return [part for value in _flagged(argv, ('-r', '--remap'), '__ns:=')
            for part in ('-r', value)]


def _can_log(argv):
    """Return the driver's can_log given with ``-p can_log:=FILE`` in argv ('' if none)."""
    given = _flagged(argv, ('-p', '--param'), 'can_log:=')
    return given[-1].split(':=', 1)[1] if given else ''


def _die_with_parent():
    # In the child before exec: SIGTERM when the parent (the testbed) dies, however it dies.
    ctypes.CDLL(None, use_errno=True).prctl(PR_SET_PDEATHSIG, signal.SIGTERM)


def start(options, argv):
    """Start the companions ``options`` ask for; return their processes."""
    remaps = _namespace_remaps(argv)
    commands = []
    if options.record:
        # The driver's CAN log, given on the command line, into the same recording.
        can_log = _can_log(argv)
        commands.append(['crossstrip_ros.clients.record', '--out', options.record,
                         *(['--can-log', can_log] if can_log else [])])
    if options.live_view:
        commands.append(['crossstrip_ros.clients.live_view',
                         '--port', str(options.live_view_port)])
    children = []
    for module, *args in commands:
        children.append(subprocess.Popen(
            [sys.executable, '-m', module, *args, *(['--ros-args', *remaps] if remaps else [])],
            start_new_session=True, preexec_fn=_die_with_parent))
    return children


def stop(children):
    """End the companions (SIGINT: each ends its file or server cleanly), SIGKILL if late."""
    for child in children:
        if child.poll() is None:
            child.send_signal(signal.SIGINT)
    for child in children:
        try:
            child.wait(STOP_WAIT)
        except subprocess.TimeoutExpired:
            child.kill()
            child.wait()
