"""
Soak the testbed with a random stream of goals, preemptions and cancels.

Reports goals sent, terminal states per kind, lost goals (no terminal state: must be 0), goals
with more than one terminal state (must be 0), crashes (exceptions in any callback: must be 0),
resident memory at start and end, and CAN frames per second. Exit status 1 if anything was lost
or crashed.

  python bench/soak.py --seconds 60      # what make test runs
  python bench/soak.py --seconds 600     # the README's 10-minute run
"""

import argparse
import os

os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')

import canopen  # noqa: E402
from crossstrip_ros.testing.soak import soak  # noqa: E402

canopen.Network.NOTIFIER_CYCLE = 0.05


def main():
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('--seconds', type=float, default=60.0)
    parser.add_argument('--seed', type=int, default=1)
    args = parser.parse_args()
    print(f'soak: {args.seconds:.0f} s of random goals on the testbed (seed {args.seed})')
    result = soak(args.seconds, args.seed)
    print(f'goals sent: {result["sent"]} in {result["seconds"]:.0f} s '
          f'({", ".join(f"{n} {k}" for k, n in sorted(result["kinds"].items()))})')
    print('terminal states: ' + ', '.join(f'{state} {n}' for state, n in
                                          sorted(result['terminal'].items())))
    print(f'lost goals: {len(result["lost"])}; goals with more than one end: '
          f'{len(result["doubled"])}; crashes: {len(result["crashes"])}')
    print(f'resident memory: {result["memory_start"]:.1f} MB at start, '
          f'{result["memory_end"]:.1f} MB at the end')
    print(f'CAN frames: {result["frame_rate"]:.0f} per second')
    for crash in result['crashes'][:5]:
        print(f'crash: {crash}')
    failed = result['lost'] or result['doubled'] or result['crashes']
    print('soak: FAILED' if failed else 'soak: passed')
    return 1 if failed else 0


if __name__ == '__main__':
    raise SystemExit(main())
