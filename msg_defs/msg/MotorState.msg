# True state of the simulated permanent-magnet synchronous motor (dq frame, amplitude invariant).
std_msgs/Header header

float64 angle               # rotor (mechanical) angle theta_r [rad]
float64 speed               # rotor (mechanical) speed omega_r [rad/s]
float64 iq                  # q-axis current [A]
float64 id                  # d-axis current [A]
float64 uq                  # q-axis voltage applied by the inverter [V]
float64 ud                  # d-axis voltage applied by the inverter [V]
float64 electrical_angle    # p * theta_r wrapped to [0, 2 pi) [rad]
float64 load_torque         # T_L [N m]
float64 disturbance         # true lumped disturbance d = -(k_b omega_r + T_L) / k_t [A]
float64 iq_ref              # i_q* the drive applies, after its current_limit [A] (lockstep: over the period ending at the stamp)
uint32 commands_clamped     # i_q commands clamped to +-current_limit since start
uint32 commands_rejected    # non-finite i_q commands refused since start

# the simulator's latched faults (ptos_sim.stepping's bit of the same name)
uint32 FAULT_MULTIPLE_MASTERS=4     # more than one publisher on iq_command: 0 A until the simulator restarts
uint32 fault_bits
