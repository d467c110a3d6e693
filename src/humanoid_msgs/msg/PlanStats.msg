# How a plan was obtained and checked.
float64 solve_time_s
uint32 iterations
string solver_status                # IPOPT's return status
float64 max_torque_ratio            # worst |tau| / limit over knots and joints, eq. (13) exact check
float64[] max_torque_ratio_per_joint
float64 max_dynamics_residual       # worst centroidal-dynamics / continuity gap after the solve
bool from_cache
