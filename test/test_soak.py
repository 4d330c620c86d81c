"""The soak's short form: 60 s (CROSSSTRIP_SOAK_SECONDS), nothing lost, nothing crashed."""

import os
from pathlib import Path
import sys

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / 'bench'))

import soak  # noqa: E402

SECONDS = float(os.environ.get('CROSSSTRIP_SOAK_SECONDS', '60'))


def test_soak_loses_no_goal_and_never_crashes():
    result = soak.soak(SECONDS, seed=2015, progress=lambda line: None)
    assert result['sent'] > SECONDS / 5
    assert result['lost'] == [] and result['doubled'] == [] and result['crashes'] == []
    assert sum(result['terminal'].values()) == result['sent']
    assert result['terminal'].get('succeeded', 0) > 0 and result['terminal'].get('rejected', 0)
    assert result['memory_end'] < result['memory_start'] + 50.0
