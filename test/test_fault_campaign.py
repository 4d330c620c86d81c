"""The fault campaign on the testbed: one test per fault kind, injected mid-goal (campaign.py)."""

import campaign
import pytest
from test_system import System


@pytest.fixture
def system(channel):
    made = System(channel).ready()
    yield made
    made.close()


@pytest.mark.parametrize('kind', list(campaign.KINDS))
def test_fault_mid_goal(system, kind):
    row = campaign.run_row(system, kind)
    assert row.detect < 1.0
    assert row.halted < 2.0
    assert 'driver fault' in row.rejected
