"""
Put this source tree (the package and the test support under test/) first on sys.path.

The benchmarks run from the source tree: ``python bench/<name>.py`` from anywhere, no
PYTHONPATH needed. The test support (``test/crossstrip_testing``) is not installed with the
package; the benchmarks share it with the tests from here.
"""

from pathlib import Path
import sys

ROOT = Path(__file__).resolve().parents[1]
for path in (ROOT / 'test', ROOT):
    if str(path) not in sys.path:
        sys.path.insert(0, str(path))
