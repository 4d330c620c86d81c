"""
Simulated CiA 402 linear-slide drives: the hardware-in-the-loop stand-in for the real slides.

:class:`SimulatedDrive` is the drive itself as a pure function of CAN frames and time
(deterministic, testable without threads or a bus); :class:`DriveHost` connects drives to a
python-can bus in real time; :class:`VirtualDrives` runs them on an in-process virtual channel;
``ros2 run crossstrip_ros slide_sim`` runs two on any interface.
"""

from crossstrip_ros.slide_sim.drive import DEFAULT_EDS, SimulatedDrive
from crossstrip_ros.slide_sim.host import DriveHost, VirtualDrives

__all__ = ['DEFAULT_EDS', 'DriveHost', 'SimulatedDrive', 'VirtualDrives']
