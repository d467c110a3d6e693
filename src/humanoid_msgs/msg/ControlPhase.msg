# The contact-phase state machine: current phase and the cause of the last switch.
uint8 STAND = 0
uint8 TAKEOFF = 1
uint8 FLIGHT = 2
uint8 LANDING = 3
uint8 FALLEN = 4
uint8 DAMPING = 5      # safe mode: joints damped, with the reason in cause

std_msgs/Header header
uint8 phase
uint8 previous_phase
string phase_name
string cause                 # why the last switch happened
float64 phase_start_time     # s of sim time when this phase began
string motion                # the motion being executed, empty in STAND
