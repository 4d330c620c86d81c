"""
A loopback CAN hub for the simulated drives and the driver, quiet: python-can-remote's server.

``python -m can_remote`` sets the root logger to DEBUG when it is imported, so a launch with
``sim:=true`` printed every connection and "Open browser to …" in its output. This runs the
same server with warnings only, says one line when it listens, and ends on SIGINT or SIGTERM
(``--linger S`` seconds after it: the launch file's, so that the driver stopped by the same
Ctrl-C still reaches its drives)::

    python -m crossstrip_ros.slide_sim.hub --port 54701 --channel crossstrip
"""

import argparse
import logging
import signal
import sys
import threading


def build_parser():
    """Return the hub's argument parser."""
    parser = argparse.ArgumentParser(
        prog='hub', description='a python-can-remote hub of a virtual CAN channel, on loopback')
    parser.add_argument('--host', default='127.0.0.1', help='address (default 127.0.0.1)')
    parser.add_argument('--port', type=int, default=54701, help='port (default 54701)')
    parser.add_argument('--channel', default='crossstrip',
                        help='the virtual channel served (default crossstrip)')
    parser.add_argument('--linger', type=float, default=0.0, metavar='S',
                        help='serve S seconds more after SIGINT or SIGTERM (a second one ends '
                             'at once): a driver stopped by the same Ctrl-C still reaches its '
                             'drives (default 0)')
    return parser


def main(argv=None):
    """Serve until SIGINT or SIGTERM; return the exit status."""
    args = build_parser().parse_args(argv)
    logging.basicConfig(format='[hub] %(levelname)s: %(message)s', level=logging.WARNING)
    from can_remote.server import RemoteServer

    try:
        server = RemoteServer(args.host, args.port, channel=args.channel, bustype='virtual')
    except OSError as error:
        print(f'[hub] error: cannot listen on {args.host}:{args.port}: {error.strerror}',
              file=sys.stderr)
        return 1
    ended, again = threading.Event(), threading.Event()

    def end(signum, frame):
        (again if ended.is_set() else ended).set()
    signal.signal(signal.SIGINT, end)
    signal.signal(signal.SIGTERM, end)
    # A frame crosses the hub between two of its threads (the sender's connection, the
    # receiver's); at Python's 5 ms switch interval each hand-off could wait that long.
    from crossstrip_ros.interpreter import freeze_garbage
    freeze_garbage()
    serving = threading.Thread(target=server.serve_forever, name='hub', daemon=True)
    serving.start()
    print(f"[hub] virtual CAN channel '{args.channel}' on ws://{args.host}:{args.port}/",
          file=sys.stderr, flush=True)
    ended.wait()
    if args.linger > 0.0:
        # ros2 launch signals every process at once: the driver's stop needs the bus.
        again.wait(args.linger)
    server.shutdown()
    server.server_close()
    return 0


if __name__ == '__main__':
    sys.exit(main())
