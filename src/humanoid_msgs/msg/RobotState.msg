# The state the controllers need, published by the sim at the control rate (sim time).
# World frame: x forward, y left, z up; metres, radians.

std_msgs/Header header            # frame_id "world"; stamp = sim time of this state
uint64 control_tick               # counts control ticks since the last reset
geometry_msgs/Pose base_pose      # floating base (link "base") in the world
geometry_msgs/Twist base_twist    # base linear and angular velocity, both in the world frame
string[] joint_name               # project joint order
float64[] joint_position          # rad
float64[] joint_velocity          # rad/s
# Four foot contact sensors, order left_toe, left_heel, right_toe, right_heel.
bool[4] foot_contact
float64[4] foot_normal_force      # N, from the touch sensors
bool non_foot_contact             # any body other than a foot touches the world or the other leg
string[] non_foot_contact_bodies  # which ones, for the logs
