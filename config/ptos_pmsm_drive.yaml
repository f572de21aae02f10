# The controller facing the simulated paper's drive (config/pmsm_60cb020c.yaml): add this file
# after the two default ones, e.g.
#   ptos run --config config/ptos_paper.yaml --config config/pmsm_60cb020c.yaml \
#            --config config/ptos_pmsm_drive.yaml
# tau_i models the drive's current loop as a first-order lag (core/controller.py): the area of
# the normalised i_q step response's deficit with the rotor locked,
# int (1 - i_q(t)/i_q(inf)) dt = 1.50 ms with Table 1's gains at 20 kHz (test_core_current_lag.py).
# Not a default: the double integrator has no current loop (tau_i = 0 is the paper's model and
# keeps Table 2 bit-identical; with 1.5 ms on the double integrator the 2 pi row settles 2.5 ms
# early).
/**/controller:
  ros__parameters:
    tau_i: 0.0015            # current-loop lag [s]
