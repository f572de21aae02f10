# Current references for several axes in one message: one controller process serving every
# drive of a bus answers each sample (one sensor_msgs/JointState of all joints) with one of
# these. joint_names[k] names the axis that iq[k] and id[k] are for (the JointState's names).
# header.stamp is the stamp of the encoder sample this command answers.
std_msgs/Header header

string[] joint_names
float64[] iq   # q-axis (torque-producing) current reference of each joint [A]
float64[] id   # d-axis (field) current reference of each joint [A]; empty means 0 for every joint
