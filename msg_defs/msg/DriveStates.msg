# The CiA 402 state of every drive on a CANopen bus (the master publishes it every few SYNCs
# and whenever a state, mode or emergency changes). Arrays are indexed alike: joint k.
std_msgs/Header header          # stamp = the SYNC whose statuswords these are

string[] joint_names
uint8[] node_ids
uint16[] statusword             # 0x6041 as last received
string[] state                  # the CiA 402 device state the statusword shows
int8[] mode                     # 0x6061 modes of operation display (10: cyclic synchronous torque)
uint16[] emcy_code              # the last EMCY error code (0: none, or reset since)
string[] emcy_name              # its name (CiA 301 / 402 ranges), "" when none
string[] fault                  # the master's latched fault of the drive, "" when none
