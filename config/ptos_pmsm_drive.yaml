# The controller facing the simulated paper's drive (config/pmsm_60cb020c.yaml). A default
# wherever the product pairs the controller with the PMSM: `ptos run` (plant pmsm, the
# default) without --config adds it after the two paper files, and `ptos offline step|compare
# --plant pmsm` read it (ptos_servo.closedloop.experiments.default_controller; --paper-controller
# leaves it out). With an explicit --config, list it yourself:
#   ptos run --config config/ptos_paper.yaml --config config/pmsm_60cb020c.yaml \
#            --config config/ptos_pmsm_drive.yaml
# Without it the paper's controller exceeds v_max on the PMSM by 4.3 % at 1 and 5 rad/s and
# 5.1 % at 20 rad/s; with it at most 2 % (doc/control-core.md).
# tau_i models the drive's current loop as a first-order lag (core/controller.py): the area of
# the normalised i_q step response's deficit with the rotor locked,
# int (1 - i_q(t)/i_q(inf)) dt = 1.50 ms with Table 1's gains at 20 kHz (test_core_current_lag.py).
# Not for the double integrator (nor the parameters' defaults): it has no current loop
# (tau_i = 0 is the paper's model and keeps Table 2 bit-identical; with 1.5 ms on the double
# integrator the 2 pi row settles 2.5 ms early). `ptos demo` reproduces the paper with the
# paper's controller (config/ptos_paper.yaml) on both plants.
/**/controller:
  ros__parameters:
    tau_i: 0.0015            # current-loop lag [s]
    # kappa_i: the drive's current deficit per unit acceleration (core/controller.py, speed
    # stage): Table 1's PI current loop has no back-EMF feed-forward (decoupling: false), so
    # while the axis accelerates its integral must ramp with the back-EMF p psi omega_r and
    # i_q trails i_q* by p psi omega_r' / K_i, K_i = k_i f_s = 0.1905 x 20 000 = 3810 V/(A s):
    # kappa_i = p psi / (k_i f_s) = k_t / (1.5 k_i f_s) = 0.712 / (1.5 x 3810) = 1.2458e-4
    # A s^2/rad from published values only (k_t, Table 1); kappa_i b = 0.1395: the drive
    # accelerates with b / 1.1395 = 0.878 b (test_core_current_deficit.py). 0 with the
    # feed-forward (current_loop.decoupling: true).
    kappa_i: 1.2458e-4       # current deficit per acceleration [A s^2/rad]
    # encoder_resolution: the rig's encoder, 2500 lines x 4 = 10 000 counts/rev (Section 5): the
    # speed stage regulates to v_max - Delta_q, Delta_q = 0.071 rad/s the worst-case speed ripple
    # its quantisation can cause in the speed loop (core/speed_stage.py): at 1 rad/s the
    # quantisation (3.2 counts a sample) rippled the cruise by +2.3...3.2 % otherwise.
    encoder_resolution: 6.283185307179586e-4  # 2 pi / 10 000 [rad]
