# Landing MPC (humanoid_mpc), Section III-B of the paper, eq. (15)-(21).
# Read by humanoid_mpc.config.load_mpc_config (and, later, by mpc_node as a ROS parameter file).
# Units: s, Hz, N, m, kg, rad.
mpc_node:
  ros__parameters:
    # Horizon from the paper: dt 0.1 s, 15 steps (1.5 s). rate_hz is also how far the fallback
    # shifts the last solution per call. The MPC alone (no WBIC in between) settles 4 m/s
    # landings with pitch rates up to ~3 rad/s at 10 Hz, 6 rad/s at 20 Hz.
    # Solved at 30 Hz, not the paper's 10 Hz (docs/decisions.md): a flip's landing is decided in its
    # first 0.1-0.2 s, while the CoM, still carried backwards by the impact, slows over the
    # heels; at 10 Hz the WBIC follows one solution's first-step force for 0.1 s of that, and
    # more back flips stood at 30 Hz with the same take-offs. The cost: 3 x the solves, ~3-6
    # ms each, for the ~2 s of a landing.
    dt: 0.1
    horizon: 15
    rate_hz: 30.0
    # s: the second solve of a landing comes this long after the touchdown's, then every
    # 1/rate_hz (0 or >= a period: no extra solve). The touchdown's solve plans from the
    # velocity before the impact (a front flip: vz -1.9 m/s, pitch momentum 8.4 kg m^2/s),
    # which the ground and the legs take out within 30-50 ms (vz ~0, 1.3 kg m^2/s 50 ms after
    # touchdown); held for a whole 0.1 s step, its force lifted the robot off again (vz +0.5 to
    # +1.0 m/s 0.1 s after touchdown, the landing hop) and the flips fell. 30 ms: once the
    # impact's fall is stopped.
    impact_resolve_s: 0.03

    # Friction pyramid |f_x|, |f_y| <= mu f_z. The pyramid's corners reach sqrt(2) mu f_z, so
    # 0.6 stays inside a true cone of ~0.85 (rubber feet on a floor); MuJoCo's default
    # sliding friction is 1.0.
    mu: 0.6

    # Normal force per contact point (four points: toe and heel of each foot).
    # f_z_min: 0, the paper's f_z > 0 (a small positive bound would stop the MPC from planning
    #   to unload a heel to pitch the body, which it needs after a flip).
    # f_z_max: 300 N per point = 600 N per foot, 1200 N in all = 5.8 x body weight (21 kg x
    #   9.81 = 206 N). Bounded by the knee: with a vertical foot force F along the hip-ankle
    #   line, tau_knee = F l1 l2 sin(q) / d (thigh l1 0.25 m, shank l2 0.28 m, d the hip-ankle
    #   distance); the 136 N m knee then carries 1030 N per leg at q = 60 deg, 730 N at 90 deg
    #   and 600 N at 120 deg (a deep crouch). 600 N per foot keeps the deepest landing crouch
    #   within the knee limit. It stops a 4 m/s fall at (1200 - 206) / 21 = 47 m/s^2, i.e.
    #   within 0.17 m of CoM travel.
    #   Not modelled here: the ankle (52.2 N m) limits the toe/heel split of one foot to
    #   |0.085 f_toe - 0.05 f_heel| <= 52 N m; at 300 N per point this holds up to the bound.
    f_z_min: 0.0
    f_z_max: 300.0

    # Weights of eq. (20), Bryson-style: weight = 1 / (acceptable error)^2 per step:
    #   roll, pitch 2000 -> 0.022 rad; yaw 400 -> 0.05 rad (no gravity torque acts on yaw).
    #   CoM x, y 1000 -> 0.03 m; z 300 -> 0.06 m, softer so that the impact is absorbed over
    #     the leg's stroke rather than fought with a force spike.
    #   omega 1 -> 1 rad/s and p_dot 1 -> 1 m/s: light damping terms.
    #   R 1e-5 per N^2 -> 316 N, about f_z_max.
    # CoM first: in the full graph the orientation-first set [2000, 2000, 400, 1000, 1000, 300,
    # 1, ...] traded the CoM for the torso's pitch after a landing with the CoM near the toes
    # (it pushed the feet forward to pitch the torso up, and the robot fell over the toes).
    # This CoM-first set settles exactly the same closed-loop cases (test_mpc.py) with a
    # shallower crouch (CoM 0.39 m instead of 0.35 m at 4 m/s) and larger orientation
    # excursions. Larger R (1e-3, 3e-3) settles fewer of the hard cases; 1e-4 the same.
    q_diag: [400.0, 400.0, 200.0, 2500.0, 2500.0, 1000.0, 1.0, 1.0, 1.0, 4.0, 4.0, 4.0]
    r_weight: 1.0e-5

    # Reference: CoM 0.05 m above its touchdown height, |pitch| clipped to 0.8 rad.
    height_offset: 0.05
    pitch_limit: 0.8

    # The lumped mass, its inertia and gravity are not node parameters: mpc_node takes the
    # mass and the composite (centroidal) inertia from the URDF through Pinocchio
    # (humanoid_mpc.config.robot_lumped_mass; at each touchdown the inertia of the touchdown
    # posture, about diag(1.19, 0.96, 0.37) kg m^2 after a vertical jump); gravity is
    # humanoid_description.model.GRAVITY. See library_test_body below.

    # 'zoh': exact zero-order-hold discretisation of the lumped-mass model; 'euler': eq. (19)
    # literally (forces reach p and Theta one step late). See humanoid_mpc/lumped_mass.py.
    # With 'euler' the 4 m/s, 3 rad/s landings end in a 1-2 rad/s rocking that does not settle.
    discretisation: zoh

    # OSQP on the sparse form of the QP (see humanoid_mpc/landing_qp.py for why not condensed).
    # eps 1e-5: the objective ends within ~1e-5 of the optimum (checked against Clarabel in the
    # tests). Polishing off: on this problem it finds no active set worth polishing, costs a
    # second factorisation and prints to stdout. The time limit (s, 0 = none) keeps a bad solve
    # inside the period: the fallback is then the last solution shifted in time.
    osqp_eps_abs: 1.0e-5
    osqp_eps_rel: 1.0e-5
    osqp_max_iter: 4000
    osqp_polishing: false
    # 80 % of the 0.1 s period (50 ms ran out on a loaded machine in the full graph).
    osqp_time_limit_s: 0.08

    # Node: plan on all four contact points once LANDING began (the paper lands on full
    # contact); solve in STAND too (off: the WBIC balances alone there).
    full_contact_landing: true
    active_in_stand: false
    stale_state_s: 0.02

# Not read by mpc_node (no node has this name; ROS passes it to none): the round numbers of a
# lumped body for the MPC library's unit tests and its benchmark
# (humanoid_mpc.config.load_mpc_config), body_inertia [ixx, iyy, izz] (or [ixx, iyy, izz, ixy,
# ixz, iyz]) about the CoM in the base frame.
library_test_body:
  ros__parameters:
    mass: 21.0
    body_inertia: [0.6, 0.55, 0.2]
