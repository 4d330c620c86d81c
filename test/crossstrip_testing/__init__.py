"""
Test support shared by the tests and the benchmarks (which never import each other).

:class:`Rig` runs simulated drives with the master, the driver node or the whole system above
them; :mod:`.can_tools` records a channel; :mod:`.processes` starts the separate-process set-up
(a python-can-remote hub on loopback, ``slide_sim``, nodes).
"""

from crossstrip_testing.can_tools import Recorder, sdo_writes, set_points
from crossstrip_testing.rig import call, Client, FAST_MASTER, FAST_MOTION, FAST_NODES, Rig, \
    slide_axes, spin_until, values, wait_terminal

__all__ = ['Client', 'FAST_MASTER', 'FAST_MOTION', 'FAST_NODES', 'Recorder', 'Rig', 'call',
           'sdo_writes', 'set_points', 'slide_axes', 'spin_until', 'values', 'wait_terminal']
