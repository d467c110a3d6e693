# Whole-body impulse control (humanoid_wbic.wbic_node), Section III-C of the paper and Kim et al.
# 2019. Read by the node as a ROS parameter file and by humanoid_wbic.config.load_config_file.
# Units: N, m, rad, s, kg. Joint arrays in the project order (humanoid_description.joints):
#   l_hip_yaw l_hip_abad l_hip_pitch l_knee l_ankle l_sh_pitch l_sh_abad l_elbow, then right.
wbic_node:
  ros__parameters:
    actuator_config: ''          # '' = config/actuators.yaml (read at start)
    # s of sim time without the phase manager's heartbeat (graph.PHASE_MANAGER_HEARTBEAT, the
    # state stamps it stepped on) before a take-off, flight or landing is damped: nobody would
    # switch the phase any more. The phase manager's own MPC timeout, 0.25 s.
    phase_manager_timeout_s: 0.25
    # Filtered inverses (humanoid_wbic/linalg.py): eigenvalues of J Jᵀ / J A⁻¹ Jᵀ above eps are
    # inverted exactly, below it the gain ramps to zero (variable-damping least squares).
    # 1e-4 = singular value 0.01: a task direction that needs > 100 rad per unit of task error
    # is filtered. 1e-6 let the CoM task under the centroidal task (σ ~ 1e-3 in x, y) command
    # 50 rad of Δq in the unit tests.
    pinv_eps_kinematic: 1.0e-4
    pinv_eps_dynamic: 1.0e-4
    # Friction pyramid per contact point. 0.6 as the MPC (config/mpc.yaml): the pyramid's
    # corners stay inside the sim's cone of 0.8.
    mu: 0.6
    fz_min: 0.0
    # 400 N per point: above the MPC's 300 N so the WBIC can add feedback on top of an MPC
    # force at its bound; the knee limit (136 N m) is the real bound and the sim clips to it.
    fz_max: 400.0
    # Safety: a state older than 20 ms of sim time (10 ticks) is stale -> damping.
    stale_state_s: 0.02
    # Landing: an MPC solution older than 2.5 MPC periods is dead -> damping; for the first
    # 50 ms of landing (the MPC's first solve after touchdown) weight-split forces are used.
    mpc_max_age_s: 0.25
    mpc_grace_s: 0.05
    # Landing: a contact point of the MPC's set is held as a contact while its sensor is
    # closed or was within this time (s): 30 ms bridges a heel's impact rebound (a few ms);
    # a foot up for longer is driven back down to the ground by the foot position task.
    landing_contact_hold_s: 0.03
    # Take-off: the plan's contact schedule holds every point down to its lift-off knot, but
    # within this time (s) of the planned lift-off a point whose sensor is open has left:
    # it is released from the contact constraint. Held, the back flip's toes (off 30 ms early,
    # the feet rolling onto the heels) made the QP ask 230-580 N m beyond the knees' limits
    # (5 % of take-off steps clipped). Earlier, open sensors are the crouch unloading them.
    takeoff_release_s: 0.05
    # |q_des - q| per joint is clipped to this (rad): a bad task cannot slam a joint.
    max_delta_q: 0.5
    # Joint torque rows in the reaction-force QP (force_qp.py): tau_ff plus the joint PD stays
    # within this share of the actuators' torque-speed interval (humanoid_actuators, at the
    # joint speeds and the bus voltage of /actuator_state; torque_limit_bus_voltage, the
    # planner's 60 - 12 V, while none has come). 0.95: the sim applies the PD at 1 kHz on a
    # state up to 1 ms newer. 0 = no torque rows (the sim clips). Without them the back flip's
    # take-off asked 5-16 N m past the hip pitch's 68 N m on 12 % of its steps.
    torque_limit_share: 0.95
    # Where no force meets the torque rows (an arm's torque is its own acceleration's: in the
    # back flip's landing the orientation and momentum tasks asked the shoulders for up to
    # 190 N m of 33.6), the joint accelerations give way, at this weight per (N m)^2 of the
    # torque they stand for (force_qp.py). 1000: 100 times what moving a leg's torque by 1 N m
    # through the forces costs (~3 N at a 0.3 m lever, Q1 1 in landing), so the forces still
    # move first. 0 = the rows are dropped instead: the command leaves the interval, the sim
    # clips it, and the arms switched between 0 and their limit tick to tick.
    torque_relaxation_weight: 1000.0
    torque_limit_bus_voltage: 48.0
    # Damping mode (FALLEN, DAMPING, every failure): tau = -kd qd. About 5 % of the joint's
    # torque limit per rad/s: stops a 2 rad/s swing without locking the joint.
    damping_kd: [2.0, 2.0, 3.0, 3.0, 2.0, 1.0, 1.0, 1.0, 2.0, 2.0, 3.0, 3.0, 2.0, 1.0, 1.0, 1.0]

    # Flight: joint PD to the planner's flight trajectory (the paper), plus the inverse
    # dynamics of its accelerations (feedforward_share). Leg gains give a
    # ~15 Hz joint loop with the reflected inertia (knee 0.08 kg m² + shank); kd ~ critical.
    flight:
      joint_kp: [40.0, 40.0, 60.0, 60.0, 40.0, 20.0, 20.0, 20.0,
                 40.0, 40.0, 60.0, 60.0, 40.0, 20.0, 20.0, 20.0]
      joint_kd: [1.5, 1.5, 2.0, 2.0, 1.5, 0.8, 0.8, 0.8, 1.5, 1.5, 2.0, 2.0, 1.5, 0.8, 0.8, 0.8]
      # The legs follow the plan's flight joint trajectory (to its landing posture), with the
      # feet kept at the plan's horizontal offset from the CoM (controller._flight: the offset
      # error at the present base pose, taken out at the hips). A torso pitched 0.2 rad at
      # touchdown would otherwise land the CoM ~5 cm ahead of the feet. Largest hip change (rad):
      foot_placement_hip_limit: 0.5
      # rad, most hip adduction (ab/ad < 0 on both sides: the foot toward the other leg) in
      # flight. Hips are 0.158 m apart; each 0.1 rad brings an ankle 4.6 cm inward, and the
      # shanks are 0.05 m thick: 0.05 rad keeps the ankles 0.11 m apart, 0.15 rad touches.
      max_hip_adduction: 0.05
      # For a plan that carries turn_sync (config/motions.yaml flight_corrections: the full
      # turns, ~5.9 rad in flight) the legs follow the plan at the time the plan has turned as
      # far as the body (controller.flight_plan_time), within turn_sync_window_s of the clock
      # (0: off).
      # 0.06 s = 13 % of the flips' 0.45 s flight: the lift-off momentum of ten perturbed
      # closed-loop front flips spread -10 % .. +2.5 % about the plan's. Those flips touched
      # down at 312-374 deg by the clock, 342-368 deg with it (docs/control_equations.md, Flight).
      turn_sync_window_s: 0.06
      # Share (0..1) of the free-floating inverse dynamics of the plan's joint accelerations
      # sent as tau_ff in flight (0: the paper's joint PD alone). With the PD alone a front
      # flip's knees lagged their extension by 0.2 rad (kp 60 x 0.2 = the 12 N m the swing
      # needs) and the feet touched down 7 cm nearer the CoM than planned; with it 0.1 rad.
      feedforward_share: 1.0
      # Touchdown timing, for a plan that carries touchdown_timing (config/motions.yaml
      # flight_corrections; the numbers are the back flip's), touchdown_timing.py and
      # docs/control_equations.md, Flight. Whether a flip stands is set by the impact's capture
      # point xi (the whole body's momentum about the feet), and a few ms of turn or flight move
      # it centimetres: the plan's legs sweep forward at ~6 m/s relative to the CoM at
      # touchdown. xi is predicted in flight from the state (L_G conserved, the CoM ballistic,
      # the feet at the plan's offset at the plan time of touchdown, turned by body_turn_share
      # of the attitude the body will have: 0.5, the share whose prediction tracked the
      # measured xi best), averaged over window_s from decision_time_s. Past target_m the plan
      # time is advanced once (the tuck opens sooner: the larger inertia slows the turn), short
      # of it delayed, by gain_s_per_m per m, at most max_advance_s / max_delay_s, the joint
      # rates rising by at most advance_rate while it ramps. target_m -0.075: the edge of the
      # band of xi of the flips that stood (-0.075..-0.099 m along the turn); 0.6 s/m: 0.03-0.05
      # s moved a measured xi by 0.08-0.16 m, and a larger gain overshoots into a forward fall.
      touchdown_timing:
        decision_time_s: 0.1
        window_s: 0.04
        target_m: -0.075
        gain_s_per_m: 0.6
        max_advance_s: 0.05
        advance_rate: 0.4       # s/s: the joint rates rise by at most 40 % while it ramps
        body_turn_share: 0.5
        max_delay_s: 0.05
      # The feet at touchdown, for a plan that carries landing_hip_offset (config/motions.yaml
      # flight_corrections; the numbers are the platform back flip's),
      # controller._landing_hip_offset and docs/control_equations.md, Flight. The 3.3 m/s fall
      # off the platform spreads the impact's capture point xi the most (each cm of the feet's
      # offset moves the momentum about them by 0.7 kg m^2/s): the flips that stood landed with
      # xi -0.007..+0.128 m (those that fell tipped forward over
      # the toes). The flight moves the feet: xi along the turn is predicted as
      # touchdown_timing does, and both hip pitches are offset by gain x (prediction - target)
      # (sign: the hips' lever along the turn at the plan's touchdown attitude), at most
      # max_offset_rad, ramped in at offset_rate. target -0.045: the middle of that band;
      # 1.0 rad/m: xi moves ~2.3 cm per cm of the feet; 0.6 rad/s: 0.15 rad in 0.25 s of the
      # flip's 0.5 s flight.
      landing_hip_offset:
        decision_time_s: 0.1
        window_s: 0.04
        target_m: -0.045
        gain_rad_per_m: 1.0
        max_offset_rad: 0.15
        offset_rate: 0.6

    # Per phase: the task list in priority order, task-space gains (kp: 1/s², kd: 1/s) and the
    # joint PD gains sent with q_des = q + Δq, qd_des = q̇_cmd (applied at 1 kHz by the sim on
    # top of tau_ff; low, because tau_ff does the work), and the QP weights Q1 (on δ_f, per N²)
    # and Q2 (on δ_fb, per (m/s²)² or (rad/s²)²).
    stand:
      # No centroidal task in stand: with both feet down and the body orientation held, a
      # sideways CoM motion makes centroidal angular momentum only the light arms could cancel
      # (σ ~ 1e-3), so a CM task above the CoM would block balance.
      tasks: [body_orientation, com_position, joint_posture]
      # Body: 100 / 20 -> 1.6 Hz, damping ratio 1. Yaw softer (no gravity torque to fight).
      body_orientation:
        kp: [100.0, 100.0, 50.0]
        kd: [20.0, 20.0, 14.0]
      centroidal_momentum:
        kd: [10.0, 10.0, 10.0]
      # CoM: 60 / 15 sideways (1.2 Hz, ζ ~ 1); z stiffer (100 / 20) to hold the height.
      com_position:
        kp: [60.0, 60.0, 100.0]
        kd: [15.0, 15.0, 20.0]
      foot_position:
        kp: [100.0, 100.0, 100.0]
        kd: [20.0, 20.0, 20.0]
      joint_posture:
        kp: [50.0, 50.0, 50.0, 50.0, 50.0, 50.0, 50.0, 50.0,
             50.0, 50.0, 50.0, 50.0, 50.0, 50.0, 50.0, 50.0]
        kd: [10.0, 10.0, 10.0, 10.0, 10.0, 10.0, 10.0, 10.0,
             10.0, 10.0, 10.0, 10.0, 10.0, 10.0, 10.0, 10.0]
      joint_kp: [20.0, 20.0, 30.0, 30.0, 20.0, 10.0, 10.0, 10.0,
                 20.0, 20.0, 30.0, 30.0, 20.0, 10.0, 10.0, 10.0]
      joint_kd: [1.0, 1.0, 1.5, 1.5, 1.0, 0.5, 0.5, 0.5, 1.0, 1.0, 1.5, 1.5, 1.0, 0.5, 0.5, 0.5]
      # f_ref in stand is only the weight split evenly: trust it little (Q1 0.01) and keep the
      # commanded floating-base acceleration (Q2 1000): 21 N of sideways force costs 4.4, a
      # 0.1 m/s² CoM-acceleration error 10. With Q1 1, Q2 100 the QP dropped the CoM command
      # and a 5 N s push toppled the robot (closed-loop check with the MuJoCo simulator).
      force_weight: 0.01
      floating_base_weight: [1000.0, 1000.0, 1000.0, 1000.0, 1000.0, 1000.0]
      # Slow crouch-and-rise: CoM height offset (m, from the nominal stand) that the reference
      # moves to at com_height_rate (m/s); com_offset_x shifts the CoM target forward (m).
      com_height: 0.0
      com_height_rate: 0.05
      # rad/s: the posture reference moves from the joints at STAND's entry to the stand pose
      # at this rate. After a landing (knees at 0.6, stand 1.1) a step change made the robot
      # drop 4 cm at 0.3 m/s onto its heels.
      posture_rate: 0.5
      # rad/s: the heading reference turns to the feet's at this rate (both feet down), under
      # the phase manager's settle_angular_speed (0.3 rad/s), so the turn is not read as moving.
      yaw_rate: 0.2
      com_offset_x: 0.0

    takeoff:
      # CoM, body orientation, posture: NOT the paper's centroidal momentum task here. With
      # both feet held, the CM task's only free directions are the 0.2 kg arms: it whipped them
      # to their torque limits and the plan's arm motion was lost. The plan's momentum is still
      # tracked through its joint trajectory (posture) and body rate. The CoM first: under the
      # body's orientation, with the hips and knees at their torque rows in the push's last
      # 125 ms, it left the back flip 0.23 m/s faster backwards than planned (m h dv = 3 kg
      # m^2/s more turn about the feet at touchdown); first, within 0.04 m/s.
      tasks: [com_position, body_orientation, joint_posture]
      body_orientation:
        kp: [150.0, 150.0, 100.0]
        kd: [25.0, 25.0, 20.0]
      centroidal_momentum:
        kd: [10.0, 10.0, 10.0]
      # CoM: x 400 / 40 (3.2 Hz, damping ratio 1.0), z soft (50 / 15: 1.1 Hz, 1.06). z: the
      # push lags the plan by 1-4 cm in height while the hips sit at their torque rows, and a
      # stiffer z fed that lag back as extra vertical thrust, spreading the flips' momentum
      # about the plan's. x: at 200 / 30 the front flip left the ground 0.03-0.11 m/s slower
      # forward than planned (of 0.23 m/s) and touched down with its CoM 7-8 cm behind the
      # heels, sitting back.
      com_position:
        kp: [400.0, 100.0, 50.0]
        kd: [40.0, 20.0, 15.0]
      foot_position:
        kp: [100.0, 100.0, 100.0]
        kd: [20.0, 20.0, 20.0]
      joint_posture:
        kp: [50.0, 50.0, 50.0, 50.0, 50.0, 50.0, 50.0, 50.0,
             50.0, 50.0, 50.0, 50.0, 50.0, 50.0, 50.0, 50.0]
        kd: [10.0, 10.0, 10.0, 10.0, 10.0, 10.0, 10.0, 10.0,
             10.0, 10.0, 10.0, 10.0, 10.0, 10.0, 10.0, 10.0]
      joint_kp: [20.0, 20.0, 30.0, 30.0, 20.0, 10.0, 10.0, 10.0,
                 20.0, 20.0, 30.0, 30.0, 20.0, 10.0, 10.0, 10.0]
      joint_kd: [1.0, 1.0, 1.5, 1.5, 1.0, 0.5, 0.5, 0.5, 1.0, 1.0, 1.5, 1.5, 1.0, 0.5, 0.5, 0.5]
      # The plan's forces are dynamically consistent with its motion: track them (Q1 0.1) but
      # let the WBIC's feedback move them (Q2 100: 10 N <-> 0.3 m/s²).
      force_weight: 0.1
      floating_base_weight: [100.0, 100.0, 100.0, 100.0, 100.0, 100.0]

    landing:
      # foot_position: only for contact points not down yet (one foot first): driven to the
      # ground where they are, first, so the body tasks cannot hold them in the air.
      # No centroidal task, as in stand and take-off: with the feet down and the body's
      # orientation held above it, its only free directions are the 0.2 kg arms. In the back
      # flip's landing it asked them to cancel the MPC's angular-momentum error (up to 190 N m
      # of a shoulder's 33.6), the arms switched between 0 and their limits tick to tick and
      # the elbows ran into their no-load speed; the body's turn is the orientation task's.
      tasks: [foot_position, body_orientation, com_position, joint_posture]
      body_orientation:
        kp: [100.0, 100.0, 50.0]
        kd: [20.0, 20.0, 14.0]
      centroidal_momentum:
        kd: [10.0, 10.0, 10.0]
      com_position:
        kp: [60.0, 60.0, 60.0]
        kd: [15.0, 15.0, 15.0]
      foot_position:
        kp: [100.0, 100.0, 100.0]
        kd: [20.0, 20.0, 20.0]
      joint_posture:
        kp: [50.0, 50.0, 50.0, 50.0, 50.0, 50.0, 50.0, 50.0,
             50.0, 50.0, 50.0, 50.0, 50.0, 50.0, 50.0, 50.0]
        kd: [10.0, 10.0, 10.0, 10.0, 10.0, 10.0, 10.0, 10.0,
             10.0, 10.0, 10.0, 10.0, 10.0, 10.0, 10.0, 10.0]
      joint_kp: [20.0, 20.0, 30.0, 30.0, 20.0, 10.0, 10.0, 10.0,
                 20.0, 20.0, 30.0, 30.0, 20.0, 10.0, 10.0, 10.0]
      joint_kd: [1.5, 1.5, 2.0, 2.0, 1.5, 0.5, 0.5, 0.5, 1.5, 1.5, 2.0, 2.0, 1.5, 0.5, 0.5, 0.5]
      # Landing tracks the MPC's forces (the paper): Q1 1 so the 1.5 s-horizon plan of the MPC
      # dominates; Q2 10 lets the floating-base acceleration give way to those forces.
      force_weight: 1.0
      floating_base_weight: [10.0, 10.0, 10.0, 10.0, 10.0, 10.0]
