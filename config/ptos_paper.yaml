# The paper's controller values (Cheng & Hu 2014, Section 5), SI units.
# ROS 2 parameter-file layout: the controller node reads the same section; the key
# /**/controller applies to a node named controller in any namespace.
# v_max: .inf disables the speed-regulation stage (the paper's Table 2 row "v_m = inf");
# set it to 100.0 or 150.0 rad/s for the speed-constrained runs.
# current_limit: the drive's current limit; u_max must not exceed it (also at run time).
# The paper gives no peak current: ASSUMED 3 x rated = 3 x 0.9 A = 2.7 A, the rated current
# being the rated torque over k_t, 0.64 N m / 0.712 N m/A = 0.9 A (read-only).
/**/controller:  # any namespace (-r __ns:=/axis1 too)
  ros__parameters:
    b: 1120.0        # plant gain k_t / J [rad/(s^2 A)]
    u_max: 1.5       # i_q limit [A]
    zeta: 0.8        # damping of the linear zone
    y_l: 1.2         # linear-zone half width [rad]
    alpha: 0.95      # acceleration discount factor
    T: 0.002         # sample period [s]
    omega_o: 110.0   # observer pole radius [rad/s]
    v_max: .inf      # speed constraint [rad/s]
    k_p: 0.1         # speed-regulation gain [A s/rad]
    observer: zoh    # zoh | paper
    current_limit: 2.7  # drive current limit [A]  ASSUMED (3 x rated 0.9 A)
