"""
``can_decode FILE``: a CAN log in CiA 301 / CiA 402 words, one frame a line (no ROS).

    can_decode bus.log [--eds config/slide_drive.eds]

Reads any of python-can's log formats (the extension: ``.log`` candump, ``.asc``, ``.blf``,
``.csv``), e.g. what the driver's ``can_log`` wrote; prints the time from the first frame, the
CAN id, the data and what the frame says (:mod:`crossstrip_ros.cia402.words`), object names
and data types from the EDS.
"""

import argparse
import sys

from crossstrip_ros.resources import shared_file


def build_parser():
    """Return can_decode's argument parser."""
    parser = argparse.ArgumentParser(
        prog='can_decode',
        description='Print a CAN log (python-can formats: .log candump, .asc, .blf, .csv) in '
                    'CiA 301/402 words: NMT, SYNC, EMCY, heartbeats, SDO reads and writes with '
                    "the objects' names, the PDOs as this driver maps them.")
    parser.add_argument('log', help='the CAN log file')
    parser.add_argument('--eds', default=shared_file('config/slide_drive.eds'),
                        help="the drives' object dictionary (default: the shipped EDS)")
    return parser


def main(argv=None):
    """Print the log; return the exit status (2: a file that cannot be read)."""
    args = build_parser().parse_args(argv)
    import can
    from crossstrip_ros.cia402.words import Dictionary, frame_words

    try:
        dictionary = Dictionary(args.eds)
    except (OSError, ValueError, KeyError) as error:
        print(f'can_decode: error: cannot read the EDS {args.eds}: {error}', file=sys.stderr)
        return 2
    try:
        start = None
        for frame in can.LogReader(args.log):
            if frame.is_error_frame:
                print(f'{frame.timestamp - (start or frame.timestamp):10.6f}  error frame')
                continue
            start = frame.timestamp if start is None else start
            print(f'{frame.timestamp - start:10.6f}  {frame.arbitration_id:03X}  '
                  f'{bytes(frame.data).hex(" "):<23}  '
                  f'{frame_words(frame.arbitration_id, frame.data, dictionary)}')
    except BrokenPipeError:             # piped into head: what was wanted is printed
        return 0
    except (OSError, ValueError) as error:
        print(f'can_decode: error: cannot read {args.log}: {error}', file=sys.stderr)
        return 2
    return 0


if __name__ == '__main__':
    sys.exit(main())
