# Actuator and battery model state, published by the sim at the control rate.
# Arrays in project joint order. Limits are at the joint (output side of the gears).

std_msgs/Header header
float64 bus_voltage          # V, eq. (5)
float64 battery_power        # W drawn from the battery, eq. (4)
bool bus_floor_active        # the bus is held at the 50 % floor (30 V)
float64[] tau_min            # N m, the torque interval of the last physics step's clip (at
float64[] tau_max            # the joint speed and bus voltage that step saw)
float64[] tau_requested      # N m, PD + feed-forward before the clip (last physics step)
float64[] tau_applied        # N m, after the clip
bool[] saturated             # the clip engaged on the last physics step
uint32[] saturated_steps     # physics steps clipped since the last published state
uint32 physics_steps         # physics steps since the last published state
uint32 steps_any_saturated   # of those, steps on which the clip engaged on any joint
