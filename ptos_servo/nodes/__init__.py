"""ROS 2 nodes: thin rclpy wiring over the pure cores (controller, simulator, recorder, replayer)."""
