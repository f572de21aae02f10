# Current references for the drive's inner current loops.
# header.stamp is the stamp of the encoder sample this command answers, so latency and
# lockstep pairing can be checked; header.frame_id is unused.
std_msgs/Header header

float64 iq   # q-axis (torque-producing) current reference [A]
float64 id   # d-axis (field) current reference [A]; 0 for a surface-mounted PMSM
