"""Recording sessions: MCAP files with ROS 2 schemas, as rosbag2 writes them (no rclpy here)."""
