"""The contact phases of the graph: humanoid_msgs/ControlPhase.msg's constants, ROS-free.

The executive (humanoid_executive) switches them, the controllers (WBIC, MPC) act on them and
the judge reads them from a bag, so they live here, in no one of those packages.
test/unit/test_invariants.py checks them against the .msg file.
"""

STAND, TAKEOFF, FLIGHT, LANDING, FALLEN, DAMPING = range(6)
PHASE_NAMES = ('STAND', 'TAKEOFF', 'FLIGHT', 'LANDING', 'FALLEN', 'DAMPING')
# Left only by a reset.
TERMINAL = (FALLEN, DAMPING)
