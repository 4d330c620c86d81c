"""
``session_report FILE.mcap``: a recorded session as a PNG and a few lines of text (no ROS graph).

    session_report session.mcap [--out report.png]

Reads what ``record`` wrote (:mod:`crossstrip_ros.recording.session`) and prints the
session: its length, its goals and how each ended with its error and reason, the driver's
faults and halts. The PNG (:mod:`crossstrip_ros.recording.report_figure`): the joints against
time with the commanded ones, the dither shaded, goal ends and faults marked; the tip's path
in the bending plane with each goal; each goal's time and error.
"""

import argparse
import sys


def build_parser():
    """Return session_report's argument parser."""
    parser = argparse.ArgumentParser(
        prog='session_report',
        description='Report a recorded session (an MCAP file record wrote): its goals and '
                    'their ends, the faults; a PNG of the joints, the tip and each goal.')
    parser.add_argument('recording', help='the MCAP file')
    parser.add_argument('--out', default='report.png',
                        help="the PNG to write (default report.png; '' none)")
    return parser


def main(argv=None):
    """Print the session and write its PNG; return the exit status (2: an unreadable file)."""
    args = build_parser().parse_args(argv)
    from crossstrip_ros.recording.session import load_session, summary_lines

    try:
        session = load_session(args.recording)
    except (OSError, ValueError) as error:
        print(f'session_report: error: cannot read {args.recording}: {error}', file=sys.stderr)
        return 2
    if not session.counts:
        print(f'session_report: error: {args.recording} holds no messages', file=sys.stderr)
        return 2
    print('\n'.join(summary_lines(session)))
    if args.out:
        try:
            from crossstrip_ros.recording.report_figure import plot_session
        except ImportError:
            print('figure skipped: matplotlib is not installed')
            return 0
        print(f'figure: {plot_session(session, args.out)}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
