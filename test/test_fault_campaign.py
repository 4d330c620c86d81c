"""The fault campaign on the testbed: one test per fault kind, injected mid-goal."""

from crossstrip_testing import campaign
import pytest

# Detected within its supervision timeout (0 for faults a frame announces) plus this, counted
# from the fault's first sign on the bus to the trip by the wall clock: the supervision judges
# by bus time, but the trip waits for a control cycle, which a busy machine delays (0.33 s seen
# beside two busy processes). How small the margin is, idle and under load, is the figure of
# bench_faults.py and bench_load.py (target 50 ms idle); this bound catches a detection that
# misses its timeout, not a late cycle.
MARGIN = 0.5
# The faults come mid-move and the recovery is judged by a goal that succeeds: the dither's
# five cycles after it would add 3.5 s a row and judge nothing of the campaign's.
NO_DITHER = {'dither_enabled': False}


@pytest.mark.parametrize('kind', list(campaign.KINDS))
def test_fault_mid_goal(rig, kind):
    row = campaign.run_row(rig('system', parameters=NO_DITHER).ready(), kind)
    assert row.onset < row.timeout + MARGIN, row
    assert row.halted < 2.0
