"""ROS 2 driver and kinematics stack for the crossed-elastic-strip continuum robot."""
