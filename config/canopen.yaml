# `ptos run --plant canopen`: the controller over CANopen with an emulated CiA 402 drive.
# For a real drive: can_interface socketcan, can_channel can0, emulate false (doc/real-drive.md).
/**/controller:
  ros__parameters:
    # a synchronous RPDO acts at the SYNC after the sample it answers: one period T later.
    # The delay adds its length to the current step response's deficit area that tau_i
    # models (config/ptos_pmsm_drive.yaml: 1.5 ms), so tau_i = 1.5 ms + T; in the
    # closed loop of the PMSM with this delay the 2 pi move then settles as without it
    tau_i: 0.0035            # [s]
/**/canopen_master:
  ros__parameters:
    can_interface: virtual   # python-can's in-process bus
    emulate: true            # the emulated drives (ptos_sim.canopen) run in this process
    node_ids: [1]
    joint_names: [rotor]
    T: 0.002                 # SYNC period = the controller's T [s]
    k_t: 0.712               # the motor's torque constant [N m/A] (i_q -> 0x6071)
    current_limit: 2.7       # -> max torque 0x6072 [A]
    # the master process (SYNC, bus reader, emulated drive, middleware) ahead of a busy
    # machine's other work (SCHED_FIFO; refused without CAP_SYS_NICE: a warning, normal priority)
    realtime_priority: 20
