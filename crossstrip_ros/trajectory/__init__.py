"""
Tip goals to joint motion (no ROS).

Validation, inverse kinematics, the dither, and the life of every goal; the ``trajectory`` node
is a thin ROS shell around :class:`GoalExecutor`.
"""

from crossstrip_ros.trajectory.executor import GoalExecutor, Settings
from crossstrip_ros.trajectory.goals import goal_id_from_stamp, GoalState, GoalStatus, \
    TERMINAL, TipGoal

__all__ = ['GoalExecutor', 'GoalState', 'GoalStatus', 'Settings', 'TERMINAL', 'TipGoal',
           'goal_id_from_stamp']
