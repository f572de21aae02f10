"""Automatic tuning and robustness studies on the closed-loop batch simulator (pure, no rclpy).

* :mod:`~ptos_servo.tuning.scenarios`: scenario sets and their evaluation (settling ratio to
  the physical limit, overshoot, speed excess);
* :mod:`~ptos_servo.tuning.tuner`: ``ptos tune`` -- scipy's optimiser over zeta, y_l, alpha,
  omega_o (and k_p);
* :mod:`~ptos_servo.tuning.report`: parameter file, markdown report and figures;
* :mod:`~ptos_servo.tuning.robustness`: ``ptos robustness`` -- Monte-Carlo percentiles.
"""
