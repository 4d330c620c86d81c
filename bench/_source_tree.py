"""
Put this source tree (the package and the test support under test/) first on sys.path.

The benchmarks run from the source tree: ``python bench/<name>.py`` from anywhere, no
PYTHONPATH needed. The test support (``test/crossstrip_testing``) is not installed with the
package; the benchmarks share it with the tests from here.
"""

import os
from pathlib import Path
import random
import sys

# Before rclpy starts: DDS on loopback, and a domain of the run's own (a benchmark run beside
# another once took a goal of the other's; the tests' session sets one of 1-100, kept).
os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
os.environ.setdefault('ROS_DOMAIN_ID', str(random.SystemRandom().randint(101, 200)))

ROOT = Path(__file__).resolve().parents[1]
for path in (ROOT / 'test', ROOT):
    if str(path) not in sys.path:
        sys.path.insert(0, str(path))
