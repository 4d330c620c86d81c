"""The ROS 2 nodes: thin shells that declare parameters, wire topics and call the core."""
