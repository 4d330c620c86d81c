"""The fault campaign on the testbed: one test per fault kind, injected mid-goal."""

from crossstrip_ros.testing import campaign
import pytest


@pytest.mark.parametrize('kind', list(campaign.KINDS))
def test_fault_mid_goal(rig, kind):
    row = campaign.run_row(rig('system').ready(), kind)
    assert row.detect < 1.0
    assert row.halted < 2.0
