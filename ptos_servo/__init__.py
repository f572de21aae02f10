"""ptos_servo: robust proximate time-optimal servomechanism (Cheng & Hu, 2014) on ROS 2.

The pure core (``ptos_servo.core``: gains, observer, control law, metrics, limits; and
``ptos_sim``: the motor simulator) imports no rclpy; the nodes in ``ptos_servo.nodes``
wire that core to topics, parameters and timers.
"""

__version__ = "0.1.0"
