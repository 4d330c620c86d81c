"""
The physical robot behind the testbed's simulated slides, and the optical tracker that sees it.

Pure numpy: :class:`PhysicalRobot` (friction hysteresis, disc drag, length change, arcs that are
not circular, base misalignment, out-of-plane motion), :class:`IdealRobot` (the paper's model),
and :class:`PlantParameters` with the defaults that reproduce the paper's errors.
"""

from crossstrip_ros.plant.robot import IdealRobot, PhysicalRobot, PlantParameters

__all__ = ['IdealRobot', 'PhysicalRobot', 'PlantParameters']
