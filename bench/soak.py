"""
Soak the testbed with a random stream of goals, preemptions and cancels.

Reports goals sent, terminal states per kind, lost goals (no terminal state: must be 0), goals
with more than one terminal state (must be 0), crashes (exceptions in any callback: must be 0),
resident memory at start and end, and CAN frames per second. Exit status 1 if anything was lost
or crashed.

  python bench/soak.py --seconds 600     # the 10-minute run in doc/faults-and-load.md
  python bench/soak.py --quick           # 10 s (make test; test/test_soak.py soaks 60 s)
"""

import argparse
import os

os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')

import _source_tree  # noqa: E402, F401 - the package and test/ on sys.path
from crossstrip_testing.soak import soak, stalled_into_a_fault  # noqa: E402
from crossstrip_testing.verdicts import add_quick_option, detail, report  # noqa: E402

MEMORY_GROWTH = 10.0      # MB over a run: 10 minutes grew 1.6 MB (doc/faults-and-load.md)


def main():
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('--seconds', type=float, default=60.0)
    parser.add_argument('--seed', type=int, default=1)
    add_quick_option(parser)
    args = parser.parse_args()
    if args.quick:
        args.seconds = 10.0
    print(f'# soak: {args.seconds:.0f} s of random goals on the testbed (seed {args.seed})')
    result = soak(args.seconds, args.seed)
    failed = result['lost'] or result['doubled'] or result['crashes']
    report(f'goals lost: {len(result["lost"])}; with more than one end: '
           f'{len(result["doubled"])}; crashes: {len(result["crashes"])}', '0, 0, 0', not failed)
    detail(f'goals sent: {result["sent"]} in {result["seconds"]:.0f} s '
           f'({", ".join(f"{n} {k}" for k, n in sorted(result["kinds"].items()))})')
    detail('terminal states: ' + ', '.join(f'{state} {n}' for state, n in
                                           sorted(result['terminal'].items())))
    for crash in result['crashes'][:5]:
        detail(f'crash: {crash}')
    growth = result['memory_end'] - result['memory_start']
    report(f'resident memory: {result["memory_start"]:.1f} MB at start, '
           f'{result["memory_end"]:.1f} MB at the end', f'growth <= {MEMORY_GROWTH:g} MB',
           growth <= MEMORY_GROWTH)
    detail(f'CAN frames: {result["frame_rate"]:.0f} per second')
    detail(f'longest control-cycle gap: {result["longest_cycle_gap"]:.3f} s (the drives fault '
           f'after {result["consumer_timeout"]:g} s without our heartbeat)')
    if not result['driver_ready']:
        detail(f'the driver ended in fault: {result["driver_fault"]}'
               + (' (a stall of this process longer than the consumer time)'
                  if stalled_into_a_fault(result) else ''))
    return 1 if failed else 0


if __name__ == '__main__':
    raise SystemExit(main())
