# A plan consumer's receipt of the /motion_plan it now holds (latched on /plan_ack, one sample
# per consumer). The phase manager starts a take-off only once every consumer it waits for
# has acknowledged the very plan it published (same stamp and motion). A consumer that acts on
# /robot_state acknowledges once it also hears it (the MPC holds the ack until its first state).
std_msgs/Header header               # stamp: when the consumer took the plan (its clock)
string node                          # the consumer: wbic_node, mpc_node
builtin_interfaces/Time plan_stamp   # header.stamp of the plan taken
string motion                        # its motion
bool accepted                        # false: the plan was malformed and is not held
string reason                        # why not, when not accepted
