"""The closed loop: the control core (:mod:`ptos_servo.core`) driving a plant of :mod:`ptos_sim`.

The scalar loop (:mod:`~ptos_servo.closedloop.simulate`), the compiled batch loop
(:mod:`~ptos_servo.closedloop.batch_loop` with its numba kernels) and the paper's offline
experiments (:mod:`~ptos_servo.closedloop.experiments`). Pure numerics; importing it never loads
rclpy.
"""
