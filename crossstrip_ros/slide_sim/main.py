"""
``ros2 run crossstrip_ros slide_sim``: simulated slide drives on a CAN channel.

A separate process, like real hardware: point it at socketcan vcan0 on a Linux testbed, or at
a python-can-remote hub on loopback where there is no kernel CAN. With ``--commands`` it reads
fault commands on stdin, one per line (``help`` lists them), so a test or a user can jam a
slide or fault a drive in the running process.
"""

import argparse
import logging
import signal
import sys
import threading

from crossstrip_ros.canbus import BusError, open_bus
from crossstrip_ros.clients.ros import split_ros_args
from crossstrip_ros.interpreter import freeze_garbage
from crossstrip_ros.slide_sim.device import COAST_DECELERATION
from crossstrip_ros.slide_sim.drive import DEFAULT_EDS, SimulatedDrive
from crossstrip_ros.slide_sim.host import DriveHost

COMMANDS = {
    'fault NODE CODE': 'raise a drive fault with the EMCY code (e.g. fault 1 0x2310)',
    'persistent-fault NODE CODE / clear-cause NODE': 'a fault that fault resets do not clear '
                                                     '(until its cause is cleared)',
    'jam NODE / unjam NODE': 'hold the slide fast, the drive seeing no error (or free it)',
    'stall NODE / unstall NODE': 'the slide stops while its demand runs on (following error)',
    'silence NODE / unsilence NODE': "stop (or resume) the drive's heartbeat",
    'freeze NODE / unfreeze NODE': "stop (or resume) the drive's TPDOs",
    'power-cycle NODE': 'switch the drive off and on',
}
_SWITCHES = {'jam': ('jammed', True), 'unjam': ('jammed', False),
             'stall': ('stalled', True), 'unstall': ('stalled', False),
             'silence': ('silent_heartbeat', True), 'unsilence': ('silent_heartbeat', False),
             'freeze': ('frozen_feedback', True), 'unfreeze': ('frozen_feedback', False)}


def apply_command(drives, line, now):
    """Apply one command line to the drives (by node id); return what it did, in words."""
    words = line.split()
    if not words:
        return ''
    if words[0] == 'help':
        return '; '.join(f'{usage}: {meaning}' for usage, meaning in COMMANDS.items())
    by_id = {drive.node_id: drive for drive in drives}
    try:
        verb, node = words[0], int(words[1], 0)
        drive = by_id[node]
    except (IndexError, ValueError, KeyError):
        raise ValueError(f'not a command for a drive of {sorted(by_id)}: {line!r} '
                         f'(try help)') from None
    if verb in _SWITCHES and len(words) == 2:
        name, value = _SWITCHES[verb]
        setattr(drive.faults, name, value)
        return f'node {node}: {name} = {value}'
    if verb in ('fault', 'persistent-fault') and len(words) == 3:
        drive.inject_fault(int(words[2], 0), now, persistent=verb == 'persistent-fault')
        return f'node {node}: {verb} {words[2]}'
    if verb == 'clear-cause' and len(words) == 2:
        drive.clear_fault_cause(now)
        return f'node {node}: fault cause cleared'
    if verb == 'power-cycle' and len(words) == 2:
        drive.power_cycle(now)
        return f'node {node}: power cycled'
    raise ValueError(f'unknown command {line!r} (try help)')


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
    parser.add_argument('--absolute-encoders', action='store_true',
                        help='encoders keep their readings through a power cycle')
    parser.add_argument('--period', type=float, default=0.001, help='tick period, s')
    parser.add_argument('--coast-deceleration', type=float, default=COAST_DECELERATION,
                        help='deceleration of a slide whose power stage is switched off while '
                             f'it moves (its friction), counts/s^2 (default '
                             f'{COAST_DECELERATION:g}; inf: it stops at once)')
    parser.add_argument('--linger', type=float, default=0.0, metavar='S',
                        help='run S seconds more after SIGINT or SIGTERM (a second one ends '
                             'at once): a driver stopped by the same Ctrl-C still brakes and '
                             'disables its drives (default 0)')
    parser.add_argument('--commands', action='store_true',
                        help='read fault commands on stdin, one per line: '
                             + '; '.join(f'{usage} ({meaning})'
                                         for usage, meaning in COMMANDS.items()))
    return parser


def _read_commands(host, drives, stop):
    for line in sys.stdin:
        try:
            with host.locked():
                done = apply_command(drives, line, host.now())
        except ValueError as error:
            logging.error('%s', error)
            continue
        if done:
            logging.info('%s', done)
    stop.set()          # stdin closed: the test (or the user) is gone


def main(argv=None):
    """
    Run the simulated drives; return the exit status.

    ROS arguments (``--ros-args ...``, which ``ros2 launch`` appends to every Node action) are
    accepted and ignored: slide_sim starts no ROS node.
    """
    ours, _ = split_ros_args(argv)
    args = build_parser().parse_args(ours)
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
    stop, again = threading.Event(), threading.Event()

    def end(signum, frame):
        (again if stop.is_set() else stop).set()
    for signum in (signal.SIGINT, signal.SIGTERM):
        signal.signal(signum, end)
    try:
        host = DriveHost(bus, [], args.period)
        drives = [SimulatedDrive(node_id, args.eds, position, now=host.now(),
                                 absolute_encoder=args.absolute_encoders,
                                 coast_deceleration=args.coast_deceleration)
                  for node_id, position in zip(args.node_ids, positions)]
        host.drives.extend(drives)
        freeze_garbage()        # the drives' host and the bus's receive thread hand off briefly
        host.start()
        logging.info('drives %s on %s:%s', args.node_ids, args.interface, args.channel)
        if args.commands:
            threading.Thread(target=_read_commands, args=(host, drives, stop),
                             daemon=True).start()
        while not stop.wait(0.2):
            if host.error is not None:
                print(f'slide_sim: error: {host.error}', file=sys.stderr)
                return 1
        if args.linger > 0.0:
            # ros2 launch signals every process at once: the driver's stop needs its drives.
            again.wait(args.linger)
        host.stop()
    except ValueError as error:
        print(f'slide_sim: error: {error}', file=sys.stderr)
        return 2
    finally:
        bus.shutdown()
    return 0


if __name__ == '__main__':
    sys.exit(main())
