# Contact-phase state machine (humanoid_executive.phase_manager_node, phase_machine.py).
# Units: s, m, rad, N, m/s, rad/s.
phase_manager_node:
  ros__parameters:
    # A RobotState older than 20 ms of sim time (10 control ticks) is stale -> DAMPING.
    stale_state_s: 0.02
    # Lift-off: FLIGHT when all four sensors open, or once the plan's lift-off time has passed
    # and the four touch sensors together read below liftoff_force_n (a sensor stuck closed, or
    # a foot dragging off last: 20 N, 10 % of the weight, is no support). Still loaded
    # liftoff_late_s after the planned lift-off: the jump failed -> STAND, ABORTED.
    liftoff_force_n: 20.0
    liftoff_late_s: 0.15
    # Sensors all open earlier than this before the planned lift-off are the crouch unloading
    # the feet (the plan drops the body at nearly 1 g), not a lift-off.
    liftoff_early_s: 0.1
    # Sensors all open before the planned lift-off count only after staying open this long
    # (s; 5 ticks), from when they opened: a flip's feet bounce off for 4-8 ms in its last push
    # (a front flip switched to FLIGHT 14 ms early and left with 90 % of its momentum). At or
    # after the planned lift-off time the switch is immediate.
    liftoff_confirm_s: 0.01
    # No touchdown 0.5 s after the planned one: something is badly wrong -> DAMPING.
    flight_timeout_s: 0.5
    touchdown_earliest_fraction: 0.5   # of the planned flight: earlier contacts are a dragging foot
    # Touchdown: the paper waits for full contact; we also start LANDING once >= 2 contact
    # points have touched, the first 4 ms (2 ticks) ago, so a late heel does not leave the
    # robot landing on joint PD alone. A point that touched counts although its sensor opened
    # again: on impact the toes chatter (a back flip waited 66 ms for two closed together).
    # 4 ms (2 ticks), not 20: each tick waited is one more of the impact on the flight's joint
    # PD, and the MPC's first solution reaches the WBIC a few ticks after LANDING begins.
    landing_min_contacts: 2
    landing_partial_s: 0.004
    # Landing needs the MPC: no solution for 2.5 MPC periods -> DAMPING.
    mpc_timeout_s: 0.25
    # Settled: all four contacts, base slower than 0.1 m/s and 0.3 rad/s for 0.5 s -> STAND.
    settle_time_s: 0.5
    settle_linear_speed: 0.1
    settle_angular_speed: 0.3
    landing_time_limit_s: 4.0
    # FALLEN: a non-foot body touches, the torso tilts more than 1 rad (57 deg; the MPC limits
    # landing pitch to 0.8 rad) outside take-off and flight, or the base is below 0.3 m (the
    # stand is 0.61 m, a deep landing crouch ~0.45 m).
    fallen_tilt_rad: 1.0
    fallen_height_m: 0.3
    # Height of the surface the robot starts on (platform scene: 0.4).
    surface_height: 0.0
    plan_time_limit_s: 0.0       # 0 = the planner's default
    # Before TAKEOFF every plan consumer acknowledges the plan on /plan_ack (PlanAck): the
    # plan, the graph's largest latched message, once reached the WBIC after the TAKEOFF phase
    # (a forward jump stood through 0.1 s of its take-off; a fixed 50 ms wait did not cover
    # it). No ack within plan_ack_wait_s of both sim and wall time (DDS runs on the wall clock,
    # the lock-step sim may run faster), or a rejection: PLAN_FAILED, in STAND. 10 s: on two
    # loaded cores a fresh MPC heard its first state 1.1-1.4 s after the plan and once missed
    # 2.7 s; a consumer still silent after three times that is not coming.
    plan_consumers: [wbic_node, mpc_node]
    plan_ack_wait_s: 10.0
    # s of sim time without every receipt before the plan is published again (same stamp).
    plan_republish_s: 0.2
    # s of sim time: TAKEOFF is published to start this far ahead, so the WBIC (which receives
    # it a few ticks late) starts the plan on time; 10 ms late made the vertical jump fall in
    # the in-process loop.
    takeoff_lead_s: 0.05
    feedback_period_s: 0.05
    watchdog_period_s: 0.01
    # Wall time without any state before the watchdog judges staleness on sim time: this node
    # is outside the lock-step and can lag a loaded machine by a few ticks without a fault.
    state_silence_wall_s: 0.25
    # Wall time without any state in TAKEOFF, FLIGHT or LANDING before the sim counts as lost
    # (its clock stops with it, so sim time cannot tell) -> DAMPING, the goal ends. 10x the
    # sim's command_timeout_s (0.5 s), the longest a live lock-step sim waits between states.
    sim_lost_wall_s: 5.0
    # Wall time to wait for /plan_motion to be discovered (and, before it, for this node's
    # first /clock: its sim time is 0 until then) before a goal fails PLAN_FAILED.
    planner_wait_s: 30.0
    # Wall time a plan request may take: the planner's largest time_limit_s (600 s, the range
    # of its parameter) + 100 s for compiling the NLP on a loaded machine.
    plan_response_wall_s: 700.0
    # Before TAKEOFF the robot must have stood still (four contacts, the settle speeds above)
    # for stand_still_s of sim time: a plan starts from rest, and a cached plan arrives while
    # the robot is still settling after the sim's start (the WBIC's stand converges within
    # ~0.5 s; 1.0 s gives it twice that). A goal that waits stand_still_wait_s
    # without it is ABORTED.
    stand_still_s: 1.0
    stand_still_wait_s: 5.0
    # A goal starts only from a robot standing still (four contacts, the settle speeds above,
    # upright), else it is refused (ABORTED) with what moves and by how much (after the sim's
    # start or a reset the robot drops onto its feet: until it has first stood still for
    # stand_still_s a goal waits for that instead). The plan is moved
    # to where the robot stands (humanoid_executive.plan_frame): the centre of its contact points,
    # its feet's heading. Tilt: a landing settles (STOOD) with the torso leaning up to 0.09 rad
    # (measured after two spins; upright within 0.01 rad 0.5 s later, and the take-off waits
    # stand_still_s), so a goal right after STOOD is not refused; 0.15 rad is the planner's
    # tolerance of a landing's secondary angles (config/motions.yaml), no longer near upright.
    start_tilt_limit_rad: 0.15
    # m the feet may be off the plan's start surface: half the lowest box a scene has (0.05 m,
    # humanoid_description.model.scene_surface_height), so a foot on the wrong surface is out.
    start_surface_tolerance_m: 0.025
    # Scenes with a box (platform, table): the box is fixed in the world, so the plan is not
    # moved; the robot must stand at the plan's start: 2 cm and 0.05 rad, 4x the < 5 mm drift
    # of a robot settling after the sim's reset, far under the > 0.1 m a motion moves it.
    fixed_scene_distance_m: 0.02
    fixed_scene_yaw_rad: 0.05
    # m: a placed plan whose knot-0 contact points are further than this from the measured
    # ones (flat scenes) is planned again from the measured stance (PlanMotion start_*): a
    # sim's start or reset stands on the plan's (0.000 m), a landing measured 0.018-0.26 m off.
    replan_stance_offset_m: 0.01
