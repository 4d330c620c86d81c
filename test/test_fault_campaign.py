"""The fault campaign on the testbed: one test per fault kind, injected mid-goal."""

from crossstrip_ros.testing import campaign
import pytest

# Detected within its supervision timeout (0 for faults a frame announces) plus this, counted
# from the fault's first sign on the bus. The load benchmark measures the margin under load.
MARGIN = 0.15


@pytest.mark.parametrize('kind', list(campaign.KINDS))
def test_fault_mid_goal(rig, kind):
    row = campaign.run_row(rig('system').ready(), kind)
    assert row.onset < row.timeout + MARGIN, row
    assert row.halted < 2.0
