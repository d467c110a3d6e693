# A planned motion: the take-off trajectory, the flight posture and the landing posture.
std_msgs/Header header
string motion                       # backflip, frontflip, spin180, forward_jump, ...
string mode                         # "aakd" or "kd"
string[] parameter_names            # the motion parameters it was planned with
float64[] parameter_values
string scene                        # flat, platform, table
float64 scene_height                # m (platform or table height; 0 for flat)
float64 dt                          # s between knots
PlanKnot[] knots                    # stance to lift-off, then the flight knots
float64 liftoff_time                # s from the start
float64 touchdown_time              # predicted, s from the start
float64[] flight_joint_position     # posture held by joint PD in flight
float64[] landing_joint_position    # posture at touchdown
geometry_msgs/Quaternion landing_base_orientation  # the landing ends in it (touchdown + landing turn)
geometry_msgs/Point landing_com_position
float64 target_rotation             # rad about target_axis (e.g. -2 pi for a back flip)
geometry_msgs/Vector3 target_axis
# The WBIC's flight corrections the motion uses (config/motions.yaml flight_corrections):
# turn_sync, touchdown_timing, landing_hip_offset. Empty: none.
string[] flight_corrections
# Planned from a measured stance (PlanMotion's start_*), not from the stand pose: it answers
# only the goal that asked for it.
bool measured_start
PlanStats stats
