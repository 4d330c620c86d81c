"""
``ros2 run crossstrip_ros slide_sim``: simulated slide drives on a CAN channel.

A separate process, like real hardware: point it at socketcan vcan0 on a Linux testbed, or at
a python-can-remote hub on loopback where there is no kernel CAN.
"""

import argparse
import logging
import signal
import sys
import threading

from crossstrip_ros.canbus import BusError, open_bus
from crossstrip_ros.slide_sim.drive import DEFAULT_EDS, SimulatedDrive
from crossstrip_ros.slide_sim.host import DriveHost


def build_parser():
    parser = argparse.ArgumentParser(
        prog='slide_sim',
        description='Run simulated CiA 402 linear-slide drives (NMT, heartbeat, SDO, PDO, '
                    'profile position, homing, faults) on a python-can channel until SIGINT or '
                    'SIGTERM. Starts no ROS node.')
    parser.add_argument('--interface', default='virtual',
                        help="python-can interface (default 'virtual'; e.g. socketcan, remote)")
    parser.add_argument('--channel', default='crossstrip',
                        help="python-can channel (default 'crossstrip'; e.g. vcan0, "
                             'ws://127.0.0.1:54701/)')
    parser.add_argument('--bitrate', type=int, default=1000000, help='bit rate (default 1e6)')
    parser.add_argument('--node-ids', type=int, nargs='+', default=[1, 2],
                        help='node ids of the drives (default 1 2)')
    parser.add_argument('--eds', default=DEFAULT_EDS, help='object dictionary of the drives')
    parser.add_argument('--positions', type=int, nargs='+', default=None,
                        help='slide positions at power-on, counts (default 0 each)')
    parser.add_argument('--period', type=float, default=0.001, help='tick period, s')
    return parser


def main(argv=None):
    """Run the simulated drives; return the exit status."""
    args = build_parser().parse_args(argv)
    logging.basicConfig(level=logging.INFO, format='[slide_sim] %(message)s')
    positions = args.positions or [0] * len(args.node_ids)
    if len(positions) != len(args.node_ids):
        print('slide_sim: error: --positions needs one value per node id', file=sys.stderr)
        return 2
    try:
        bus = open_bus(args.interface, args.channel, args.bitrate)
    except BusError as error:
        print(f'slide_sim: error: {error}', file=sys.stderr)
        return 1
    stop = threading.Event()
    for signum in (signal.SIGINT, signal.SIGTERM):
        signal.signal(signum, lambda *_: stop.set())
    try:
        host = DriveHost(bus, [], args.period)
        drives = [SimulatedDrive(node_id, args.eds, position, now=host.now())
                  for node_id, position in zip(args.node_ids, positions)]
        host.drives.extend(drives)
        host.start()
        logging.info('drives %s on %s:%s', args.node_ids, args.interface, args.channel)
        while not stop.wait(0.2):
            if host.error is not None:
                print(f'slide_sim: error: {host.error}', file=sys.stderr)
                return 1
        host.stop()
    except ValueError as error:
        print(f'slide_sim: error: {error}', file=sys.stderr)
        return 2
    finally:
        bus.shutdown()
    return 0


if __name__ == '__main__':
    sys.exit(main())
