"""
Put this source tree (the package and the test support under test/) first on sys.path.

The benchmarks run from the source tree: ``python bench/<name>.py`` from anywhere, no
PYTHONPATH needed. The test support (``test/crossstrip_testing``) is not installed with the
package; the benchmarks share it with the tests from here.
"""

import atexit
import os
from pathlib import Path
import shutil
import sys
import tempfile

ROOT = Path(__file__).resolve().parents[1]
for path in (ROOT / 'test', ROOT):
    if str(path) not in sys.path:
        sys.path.insert(0, str(path))

from crossstrip_testing.isolation import claim_domain  # noqa: E402

# Before rclpy starts: DDS on loopback, and a domain of the run's own, claimed (a benchmark
# run beside another once took a goal of the other's); one set by the caller is kept.
os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
if 'ROS_DOMAIN_ID' not in os.environ:
    os.environ['ROS_DOMAIN_ID'] = str(claim_domain())

# A ROS_HOME of the run's own (removed at its end): the drivers' session records of one run
# never meet another's on a reused hub port, nor fill the user's ~/.ros; one set is kept.
if 'ROS_HOME' not in os.environ:
    os.environ['ROS_HOME'] = tempfile.mkdtemp(prefix='crossstrip-ros-home-')
    atexit.register(shutil.rmtree, os.environ['ROS_HOME'], ignore_errors=True)
