"""
Kinematic model of the crossed-strip robot (pure numpy; no ROS needed).

>>> from crossstrip_ros.kinematics import CrossStripModel
>>> model = CrossStripModel(length=0.078, sheath_inner_diameter=0.004)
>>> model.tip(0.0, 0.03).tolist()
[0.0, 0.078]
"""

from crossstrip_ros.kinematics.inverse import IKSolution, REACHED_TOLERANCE
from crossstrip_ros.kinematics.model import (
    CrossStripModel, DEFAULT_Q1_LIMITS, DEFAULT_Q2_LIMITS)

__all__ = ['CrossStripModel', 'IKSolution', 'REACHED_TOLERANCE', 'DEFAULT_Q1_LIMITS',
           'DEFAULT_Q2_LIMITS']
