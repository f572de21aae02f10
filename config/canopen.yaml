# `ptos run --plant canopen`: the controller over CANopen with an emulated CiA 402 drive.
# For a real drive: can_interface socketcan, can_channel can0, emulate false (doc/real-drive.md).
/**/controller:
  ros__parameters:
    # a synchronous RPDO acts at the SYNC after the sample it answers: one period T
    input_delay: 0.002       # [s]
    # the current-lag model tau_i of ptos_pmsm_drive.yaml carries over to a delay of whole
    # periods (the lag driven by the command acting, the commands in flight predicted through
    # it); the current-deficit model kappa_i (speed stage) takes each command acting within
    # its sample: off. Offline, 2 pi on the PMSM a period late settles 0.7 % after the
    # undelayed drive model with tau_i kept, 3.5 % with tau_i = 0
    kappa_i: 0.0             # [A s^2/rad]
/**/canopen_master:
  ros__parameters:
    can_interface: virtual   # python-can's in-process bus
    emulate: true            # the emulated drives (ptos_sim.canopen) run in this process
    node_ids: [1]
    joint_names: [rotor]
    T: 0.002                 # SYNC period = the controller's T [s]
    k_t: 0.712               # the motor's torque constant [N m/A] (i_q -> 0x6071)
    current_limit: 2.7       # -> max torque 0x6072 [A]
    # the SYNC, the bus reader and the emulated drive ahead of a busy machine's other work
    # (SCHED_FIFO; refused without CAP_SYS_NICE: a warning, normal priority)
    realtime_priority: 20
