# Parameters of pd_stand_node, the minimal joint-PD controller used by sim tests.
pd_stand_node:
  ros__parameters:
    pose: stand
    # Leg gains: 300 N m/rad holds the stance within ~1 cm of sag (knee load ~ 30 N m);
    # kd = 6 N m s/rad damps the leg (reflected inertia up to 0.08 kg m^2 at the knee).
    leg_kp: 300.0
    leg_kd: 6.0
    arm_kp: 20.0
    arm_kd: 0.5
