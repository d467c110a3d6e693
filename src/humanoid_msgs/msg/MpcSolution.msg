# Landing MPC solution (lumped-mass model). State layout x = [roll pitch yaw, p, omega, p_dot].
std_msgs/Header header              # stamp = sim time of the state it was solved from
uint64 control_tick                 # the RobotState tick it answers
float64 dt                          # s
uint32 horizon                      # N steps
bool[4] contact_mask                # contacts the forces are for
float64[] contact_force             # N x 4 x 3, row-major [step][contact][xyz], N
float64[] reference_state           # (N+1) x 12
float64[] predicted_state           # (N+1) x 12
bool success
bool from_fallback                  # the last good solution shifted in time
string status                       # OSQP status or the reason for no solution
float64 solve_time_s
uint32 iterations
