"""The soak's short form: 60 s (CROSSSTRIP_SOAK_SECONDS), nothing lost, nothing crashed."""

import os

from crossstrip_testing.soak import soak
import pytest

pytestmark = pytest.mark.study      # the tier (doc/tests-and-benchmarks.md)

SECONDS = float(os.environ.get('CROSSSTRIP_SOAK_SECONDS', '60'))


def test_soak_loses_no_goal_and_never_crashes():
    result = soak(SECONDS, seed=2015, progress=lambda line: None)
    summary = {k: v for k, v in result.items() if k not in ('lost', 'doubled', 'kinds')}
    # Something was soaked (how many goals fit in the time is the benchmark's figure).
    assert result['sent'] >= 5, summary
    assert result['lost'] == [] and result['doubled'] == [], result
    assert result['crashes'] == [], summary
    assert sum(result['terminal'].values()) == result['sent'], summary
    assert result['terminal'].get('succeeded', 0) > 0, summary
    assert result['terminal'].get('rejected', 0) > 0, summary
    assert result['memory_end'] < result['memory_start'] + 50.0, summary
    # Ready at the end: a fault is a failure, whatever stalled (before, a stall of the process
    # longer than the drives' consumer time was an excuse; a freeze of the machine itself is
    # the suite's one reason to run a test again).
    assert result['driver_ready'], summary
