"""The control core: PTOS gains, extended state observer, control law, metrics, limits.

Pure numerics (numpy/scipy); importing it never loads rclpy.
"""
