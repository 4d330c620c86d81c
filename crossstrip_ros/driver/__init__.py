"""
The CANopen CiA 402 master for the two slides (no ROS).

It boots, configures, enables, homes, moves and supervises the drives; the ``driver`` node is
a thin ROS shell around :class:`SlideMaster`.
"""

from crossstrip_ros.driver.config import AxisConfig, MasterConfig
from crossstrip_ros.driver.master import SlideMaster

__all__ = ['AxisConfig', 'MasterConfig', 'SlideMaster']
