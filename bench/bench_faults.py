"""
The fault campaign's figures: each simulated fault injected mid-goal on the testbed.

Prints, per fault: time to detect (from the injection, and from the fault's first sign on the
bus against the supervision timeout + 50 ms), time until both slides are halted, the aborted
goal's reason, and the time from ``recover`` to the next goal's success. The same scenario as
the tests in test/test_fault_campaign.py (which assert the behaviour).
Run: make bench (or python bench/bench_faults.py [--quick],
after source install/setup.bash)
"""

import argparse
import os
import uuid

os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')

import _source_tree  # noqa: E402, F401 - the package and test/ on sys.path
from crossstrip_testing import campaign  # noqa: E402
from crossstrip_testing.rig import Rig, TIGHT_SUPERVISION  # noqa: E402
from crossstrip_testing.verdicts import (add_quick_option, quiet_logs, Table,  # noqa: E402
                                         verdict)

QUICK_KINDS = 2      # --quick: the first two kinds of fault


def main():
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    add_quick_option(parser)
    quick = parser.parse_args().quick
    quiet_logs()
    table = Table('fault (injected mid-goal)', 'detected after',
                  'from its onset on the bus (target: timeout + 50 ms)', 'both axes halted after',
                  'goal aborted with', 'recover to next goal succeeded')
    kinds = list(campaign.KINDS)[:QUICK_KINDS] if quick else list(campaign.KINDS)
    for kind in kinds:
        rig = Rig(f'bench-faults-{uuid.uuid4().hex[:8]}', 'system',
                  parameters=TIGHT_SUPERVISION).ready()
        try:
            row = campaign.run_row(rig, kind)
        finally:
            rig.close()
        reason = row.aborted.replace('driver fault: fault: ', '').replace('; call recover', '')
        on_time = verdict(row.onset <= row.timeout + 0.05)
        table.add(kind, f'{row.detect * 1e3:.0f} ms',
                  f'{row.onset * 1e3:.0f} ms (timeout {row.timeout * 1e3:.0f} ms: {on_time})',
                  f'{row.halted * 1e3:.0f} ms', reason[:90], f'{row.recovered:.2f} s')
    table.show()


if __name__ == '__main__':
    main()
