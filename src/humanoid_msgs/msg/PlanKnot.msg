# One knot of a planned trajectory (world frame).
float64 time                               # s from the plan's start
geometry_msgs/Pose base_pose
geometry_msgs/Twist base_twist             # world frame
float64[] joint_position                   # project joint order
float64[] joint_velocity
geometry_msgs/Point com_position
geometry_msgs/Vector3 com_velocity
geometry_msgs/Vector3 com_acceleration
geometry_msgs/Vector3 centroidal_angular_momentum   # kg m^2/s about the CoM
geometry_msgs/Point[4] contact_position    # contact order left_toe, left_heel, right_toe, right_heel
geometry_msgs/Vector3[4] contact_force     # N, exerted by the ground on the robot
bool[4] in_contact                         # the fixed contact schedule
