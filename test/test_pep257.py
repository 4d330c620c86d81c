"""ament_pep257 on the package, its tests and benchmarks (the ament_python linter test)."""

from pathlib import Path

from ament_pep257.main import main
import pytest

ROOT = Path(__file__).resolve().parents[1]
CHECKED = [str(ROOT / name) for name in ('crossstrip_ros', 'test', 'bench', 'launch', 'setup.py')]


@pytest.mark.linter
@pytest.mark.pep257
def test_pep257():
    rc = main(argv=CHECKED)
    assert rc == 0, 'Found code style errors / warnings'
