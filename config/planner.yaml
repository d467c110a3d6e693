# ROS parameters of the AAKD planner node (humanoid_planner/planner_node.py).
# Every value is checked by the node's on-set callback (ranges in planner.PlannerSettings.RANGES).
planner_node:
  ros__parameters:
    # Wall time: the planner needs no sim clock, and on /clock (500 Hz) its idle
    # MultiThreadedExecutor woke for every tick: 25 % of a core of this 2-core machine in a
    # graph run. Its plans are stamped with the sim time where they enter the graph, on
    # /motion_plan (the phase manager).
    use_sim_time: false
    motions_file: ""                 # "" = config/motions.yaml of the repository
    # mu of the linearised friction pyramid, eq. (11). Below the WBIC's 0.6 (config/wbic.yaml),
    # itself below the sim's 0.8: the spin's last stance knots used the full 0.7 for its yaw
    # torque, which the WBIC could not give (take-off yaw rate 6.2 for a planned 7.75 rad/s).
    # A motion may plan at its own (config/motions.yaml: the back flip at 0.4).
    friction_coefficient: 0.5
    nominal_bus_voltage: 60.0        # V, full battery
    bus_droop_margin: 12.0           # V: AAKD torque-speed lines at 60 - 12 = 48 V
    # AAKD constraint uses 80 % of the linear limits: eq. (14)'s error (the exact check of the
    # plans stays under 0.9) plus room for the WBIC's feedback on the bottleneck joint. At
    # 0.85 the front flip's plan used 0.88 of the hip pitch's 68 N m; tracking it asked up to
    # 38 N m more (20 % of the take-off steps clipped without the WBIC's torque rows; with
    # them the QP took the torque out of the forces: a 175 N backward push at lift-off, the
    # landing 0.12 m short). At 0.80 it lands 0.03 m from its spot; the five jumps unchanged.
    # A motion may set its own (motions.yaml: the back flips cannot be planned under 0.85).
    torque_margin: 0.80
    max_contact_force: 600.0         # N per point contact
    # N, floor of each stance contact's normal force (0: the paper's f_z >= 0). A floor keeps a
    # take-off from planning a near free-fall crouch on unloaded feet, which the WBIC cannot track.
    min_contact_force: 0.0
    max_joint_acceleration: 150.0    # rad/s^2 per joint (bounds the inertia eq. 14 neglects)
    # rad, most hip adduction in flight (both legs; the model has no self-collision): hips are
    # 0.158 m apart, each 0.1 rad moves an ankle 4.6 cm inward; 0.15 rad makes the shanks touch.
    max_flight_hip_adduction: 0.05
    # m, least base-frame lateral distance of the left toe (heel) from the right one in flight.
    # The foot boxes are 0.04 m wide and the legs collide in the sim: 0.04 m contact + 0.04 m
    # for the knot spacing and the tracking error. (A flip that splayed its hips crossed heels.)
    min_flight_foot_separation: 0.08
    # m, lowest base origin over the start surface in the take-off stance (stand: 0.608 m): the
    # phase manager's torso-down line (fallen_height_m 0.30) + 0.03 m for tracking error.
    min_stance_base_height: 0.33
    # m, lowest surface of the forearms' cylinders over the start surface in the take-off
    # stance of a plan from a measured start: the phase manager calls any non-foot contact a
    # fall; 0.05 m is the margin the platform flip keeps from the box edge (arm_edge_clearance).
    min_stance_forearm_height: 0.05
    # rad, hip yaw within +-this and hip ab/ad within [-max_flight_hip_adduction, this] at the
    # touchdown knot: a landing stance (the jumps that land touch down within 0.11 rad), not the
    # 0.6 rad straddle the flips and the table jump planned without it.
    touchdown_hip_yaw_limit: 0.15
    touchdown_hip_abduction_limit: 0.15
    terminal_posture_weight: 20.0    # landing posture weight multiplier at touchdown
    acceleration_smoothing: 2.0e-5   # weight of the joint/base acceleration term
    time_limit_s: 120.0              # default and maximum CPU time per request's solve, s
    max_iterations: 1000
    tolerance: 1.0e-6                # IPOPT tol and constr_viol_tol
    residual_tolerance: 1.0e-5       # max dynamics / continuity gap of an accepted plan
    cache_size: 32                   # plans kept for identical requests
    queue_size: 4                    # requests waiting for the solver; more are refused
    # At start, in the background (idle CPU only): every orientation sequence's model (adam)
    # and per-knot derivative blocks (kernels loaded), 5-10 s of CPU; a request that needs a
    # solve then builds only its NLP (1-2 s, not 5-10 s). A cached plan is answered at once
    # either way. Off: a graph start (every test, every run_motion.sh) does not pay for it;
    # start.sh --param planner:warm_up:=true for a session of new requests.
    warm_up: false
    prebuild: [""]                   # motions whose NLPs are compiled at start ("" = none)
    # Folder of successful plans kept between planner processes (humanoid_planner.plan_cache:
    # keyed by the request, these settings, the actuator model and the planner's sources), ""
    # = none. scripts/start.sh sets <repo>/build/plan_cache (HUMANOID_PLAN_CACHE overrides,
    # empty turns it off): a flip's NLP build and solve take 60-100 s here, a read 0.1 s.
    plan_cache_dir: ""
    weights:                         # eq. (8) Q_X per block of X_k
      base_position: 2.0
      base_orientation: 5.0
      joint_position: 0.5
      base_velocity: 0.01
      base_angular_rate: 0.01
      joint_velocity: 0.002
      com_position: 2.0
      com_velocity: 0.05
      com_acceleration: 1.0e-4
      cam: 0.01
      cam_rate: 1.0e-4
      contact_position: 0.0
      contact_force: 2.0e-6
