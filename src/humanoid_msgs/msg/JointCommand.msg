# Joint-level command to the motor drivers. The sim applies it at physics rate, as the drivers
# do on the robot:  tau = tau_ff + kp (q_des - q) + kd (qd_des - qd), then clips tau to the
# actuator model at the present joint speed and bus voltage.
# Arrays are in the project's joint order (humanoid_description.joints.JOINT_NAMES), one entry
# per joint; name may be empty (then the project order is implied) or must list that order.

uint8 MODE_TRACK = 0      # apply the PD + feed-forward law above
uint8 MODE_DAMPING = 1    # safe mode: tau = -kd_damping qd, the other fields are ignored

std_msgs/Header header
uint64 control_tick       # the sim control tick (RobotState.control_tick) this command answers
uint8 mode
string source             # who sent it, for the logs (e.g. "wbic/TAKEOFF")
string[] name
float64[] q_des           # rad
float64[] qd_des          # rad/s
float64[] tau_ff          # N m
float64[] kp              # N m/rad, >= 0
float64[] kd              # N m s/rad, >= 0
