"""The servo drive around the PTOS law: one controller sample as a pure state machine.

No rclpy (a test checks it): the controller node only converts messages and times and
calls :class:`~ptos_servo.drive.loop.ControlLoop`.

* :mod:`~ptos_servo.drive.state` -- drive states (CiA 402 / IEC 61800-7 as the model) and
  the published modes beyond the PTOS law's own;
* :mod:`~ptos_servo.drive.monitors` -- following error against a nominal model, stall;
* :mod:`~ptos_servo.drive.ratelimit` -- log lines at most once per interval;
* :mod:`~ptos_servo.drive.loop` -- the control loop: sample validation, latched faults,
  hold-on-start, targets and soft limits, quick stop, the output to publish;
* :mod:`~ptos_servo.drive.move` -- one MoveTo goal followed over the loop's outputs: start,
  settling (the metric of ``ptos analyze``), overshoot, peak speed, timeout, fault, the end.
"""
