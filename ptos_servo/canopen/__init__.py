"""The CANopen master of CiA 402 drives (pure: python-canopen and python-can, no rclpy).

:mod:`~ptos_servo.canopen.profile` names the CiA 301/402 objects, states and error codes;
:mod:`~ptos_servo.canopen.units` converts between SI and the drive's units;
:mod:`~ptos_servo.canopen.startup` brings one drive up step by step;
:mod:`~ptos_servo.canopen.cycle` pairs SYNCs with the drives' TPDOs and the commands;
:mod:`~ptos_servo.canopen.sync_clock` sends the SYNC; :mod:`~ptos_servo.canopen.faults`
latches faults and :mod:`~ptos_servo.canopen.watch` checks heartbeats, SYNC and the bus;
:mod:`~ptos_servo.canopen.health` makes the ``/diagnostics`` status;
:mod:`~ptos_servo.canopen.master` is the bus master (its view of each drive:
:mod:`~ptos_servo.canopen.drive_view`) that the ROS node
(:mod:`ptos_servo.nodes.canopen_master`) wires.
"""
