"""ptos_sim: the plants the controller is proven on (pure Python, no rclpy).

Every plant implements :class:`ptos_sim.plant.Plant`: the paper's double integrator (1)
and the PMSM (22) with its 20 kHz current loops, inverter and encoder.
"""
