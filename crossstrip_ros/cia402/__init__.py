"""
CANopen CiA 402 (drives and motion control) protocol rules, as data; no I/O, no ROS.

Shared by the master (:mod:`crossstrip_ros.driver`) and the simulated drives
(:mod:`crossstrip_ros.slide_sim`).
"""
