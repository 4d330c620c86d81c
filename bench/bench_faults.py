"""
The fault campaign's figures: each simulated fault injected mid-goal on the testbed.

Prints, per fault: time to detect (from the injection, and from the fault's first sign on the
bus against the supervision timeout + 50 ms), time until both slides are halted, the aborted
goal's reason, and the time from ``recover`` to the next goal's success. The same scenario as
the tests in test/test_fault_campaign.py (which assert the behaviour). Run: make bench
"""

import os
import uuid

os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')

import canopen  # noqa: E402
from crossstrip_ros.testing import campaign  # noqa: E402
from crossstrip_ros.testing.rig import Rig, TIGHT_SUPERVISION  # noqa: E402
from crossstrip_ros.testing.verdicts import quiet_logs, verdict  # noqa: E402

canopen.Network.NOTIFIER_CYCLE = 0.05


def main():
    quiet_logs()
    print('| fault (injected mid-goal) | detected after | from its onset on the bus (target: '
          'timeout + 50 ms) | both axes halted after | goal aborted with | recover to next '
          'goal succeeded |')
    print('|---|---|---|---|---|---|')
    for kind in campaign.KINDS:
        rig = Rig(f'bench-faults-{uuid.uuid4().hex[:8]}', 'system',
                  parameters=TIGHT_SUPERVISION).ready()
        try:
            row = campaign.run_row(rig, kind)
        finally:
            rig.close()
        reason = row.aborted.replace('driver fault: fault: ', '').replace('; call recover', '')
        on_time = verdict(row.onset <= row.timeout + 0.05)
        print(f'| {kind} | {row.detect * 1e3:.0f} ms | {row.onset * 1e3:.0f} ms (timeout '
              f'{row.timeout * 1e3:.0f} ms: {on_time}) | {row.halted * 1e3:.0f} ms | '
              f'{reason[:90]} | {row.recovered:.2f} s |', flush=True)


if __name__ == '__main__':
    main()
