# PMSM simulator: the paper's rig (Cheng & Hu 2014, Section 5, motor 60CB020C), SI units.
# Values marked ASSUMED are not given in the paper; they are typical of a 60 mm, 200 W,
# 220 V AC servo motor. psi = k_t / (1.5 p) and J = k_t / b are derived, not set.
# The drive's peak current, SimulatorSettings.current_limit = 2.7 A (node parameter
# current_limit; i_q* is clamped to +-2.7 A), is ASSUMED 3 x the rated 0.9 A.
simulator:
  ros__parameters:
    motor:
      pole_pairs: 4          # pole pairs p
      k_t: 0.712             # torque constant [N m/A]
      b: 1120.0              # b = k_t / J [rad/s^2 per A], identified on the rig
      R_s: 5.8               # stator resistance per phase [ohm]  ASSUMED
      L_d: 0.011             # d-axis inductance [H]              ASSUMED
      L_q: 0.011             # q-axis inductance [H]              ASSUMED (surface-mounted: L_d = L_q)
      k_b: 0.0               # viscous friction [N m s/rad] (paper: 0)
      coulomb: 0.0           # Coulomb friction [N m]
      v_dc: 311.0            # DC bus [V]                         ASSUMED (rectified 220 V)
    current_loop:            # Table 1, per-sample discrete PID gains [V/A]
      kp_q: 19.053
      ki_q: 0.1905
      kd_q: 18.1
      kp_d: 43.301
      ki_d: 0.1443
      kd_d: 0.0
      f_s: 20000.0           # sampling and PWM frequency [Hz]
      anti_windup: true      # conditional integration under voltage saturation
      decoupling: false      # dq feed-forward decoupling (off, as in the paper)
    encoder:
      counts_per_rev: 10000  # 2500 lines x 4 quadrature
      noise_std: 0.0         # Gaussian angle noise [rad] before quantisation
      seed: 0
    load_torque: 0.0         # constant load torque T_L [N m]
