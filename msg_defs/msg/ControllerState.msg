# State of the robust PTOS position controller, published every control cycle.
# Quantities and names follow Cheng & Hu (2014); SI units (REP 103).

# mode: which law produced the command
uint8 MODE_IDLE=0               # no set-point yet and hold_on_start false: command 0 A
uint8 MODE_PTOS=1               # PTOS law (11), outside the linear zone
uint8 MODE_SPEED_REGULATION=2   # speed-regulation law (21), |v_hat| held at v_max
uint8 MODE_HOLD=3               # PTOS law inside its linear zone (|e| <= y_l): settling / holding
uint8 MODE_FAULT=4              # a fault is latched: command 0 A until ~/reset_fault
uint8 MODE_QUICK_STOP=5         # braking to rest under control (SIGINT/SIGTERM, cancel), then 0 A
uint8 MODE_DISABLED=6           # after a quick stop: command 0 A until ~/reset_fault re-enables

# fault_bits: bitwise OR of these; latched until ~/reset_fault (std_srvs/Trigger)
uint32 FAULT_NONE=0
uint32 FAULT_ENCODER_TIMEOUT=1      # no encoder sample within the configured timeout
uint32 FAULT_ENCODER_NONFINITE=2    # an encoder sample was NaN or Inf
uint32 FAULT_ENCODER_JUMP=4         # an encoder sample moved further than the motor can in one sample
uint32 FAULT_ENCODER_STAMP=8        # an encoder stamp not after the previous one (backwards or repeated)
uint32 FAULT_MULTIPLE_SOURCES=16    # more than one publisher on the encoder topic
uint32 FAULT_FOLLOWING_ERROR=32     # |y - y_model| of the nominal model beyond following_error_window
uint32 FAULT_STALL=64               # |u| at u_max while the encoder did not move for stall_time
uint32 FAULT_NO_ENCODER=128         # no encoder sample since start (clears at the first valid one)
uint32 FAULT_SAMPLE_RATE=256        # the median encoder interval off T by more than sample_rate_tolerance

std_msgs/Header header          # stamp = the encoder sample this cycle used

float64 setpoint                # r, target position [rad]
float64 position                # y, measured position [rad]
float64 error                   # e = r - y [rad]
float64 velocity_estimate       # v_hat, observer velocity estimate [rad/s]
float64 disturbance_estimate    # d_hat, observer lumped disturbance estimate [A]
float64 u_unsaturated           # control before the actuator limit [A]
float64 u_applied               # control after saturation to +-u_max, as commanded [A]
uint8 mode
uint32 fault_bits

# command_latency: this controller's own share of the input delay, from the encoder sample's
# stamp to the publication of the cycle answering it (realtime, system clock: the sample's
# delivery and this cycle's computation; the command's delivery to the drive comes on top, so
# the drive's delay -- the observer's input_delay -- is a little more); 0 in lockstep (the
# plant waits: on simulated time the command acts at its sample); NaN when this state
# answers no sample (a watchdog's or the last words' 0 A)
float64 command_latency         # [s]
