"""
Tip goals to joint motion (no ROS).

Validation, inverse kinematics, the dither, and the life of every goal; the ``trajectory`` node
is a thin ROS shell around :class:`GoalExecutor`.
"""

from crossstrip_ros.trajectory.executor import GoalExecutor, GoalStatus, Settings, TipGoal

__all__ = ['GoalExecutor', 'GoalStatus', 'Settings', 'TipGoal']
