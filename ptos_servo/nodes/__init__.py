"""ROS 2 nodes (rclpy): thin wrappers of the pure core."""
