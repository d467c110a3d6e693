# Motion library of the AAKD planner's motion selector (humanoid_planner.motions).
#
# Every motion starts at rest in the nominal 'stand' pose (humanoid_description.poses) and its
# horizon runs from that start through the stance (crouch, then push) and the flight, to the
# touchdown knot, where the terminal set X_term is imposed. One dt per motion; the knots are
# round(duration / dt) per phase. The reference X_ref interpolates from the initial state to the
# terminal state (see humanoid_planner.reference).
#
# Per motion:
#   scene:              flat | platform | table (humanoid_description.model.SCENES)
#   sequence:           orientation parameterisation, main axis first: yxz (flips) or zyx
#   stance_duration:    s, take-off stance (all four contacts fixed on the start surface)
#   flight_duration:    s, lift-off to touchdown (default; may be a parameter)
#   rotation:           rad, terminal main angle (first angle of the sequence): a back flip is
#                       -2 pi about +y (torso rotates backward), a front flip +2 pi, spin +pi yaw
#   displacement:       [dx, dy] m, the landing spot: the mean contact point at touchdown from
#                       its start (where the robot comes to rest: the touchdown capture point
#                       is over it; the CoM itself lands behind it by the speed it carries)
#   displacement_tolerance: [tx, ty] m, half-width of the landing spot's box
#   liftoff_rotation_fraction: share of the rotation the reference makes in stance
#   sagittal_symmetry:  optional, true: left joints = right joints, no roll, yaw or sideways
#                       motion at any knot (the flips: their unconstrained optimum twisted)
#   min_touchdown_knee_height: optional, m: the knee joints at least this high over the landing
#                       surface at touchdown (the platform back flip; see there)
#   torque_margin:      optional, the AAKD torque margin of this motion (planner.yaml's
#                       torque_margin otherwise)
#   min_contact_force:  optional, N, the floor of each stance contact's f_z for this motion
#                       (planner.yaml's min_contact_force otherwise)
#   friction_coefficient: optional, the mu of this motion's friction pyramid (planner.yaml's
#                       friction_coefficient otherwise)
#   dt:                 optional, s, this motion's knot spacing (the file's dt otherwise)
#   capture_time_scale: optional, this motion's terminal capture-time share (terminal's
#                       otherwise)
#   capture_point_along_turn: optional, m, this motion's touchdown capture point place along its
#                       turn (terminal's otherwise)
#   landing_turn:       optional, rad >= 0: the turn the landing makes after touchdown; the
#                       plan touches down this much short of the rotation (its sign)
#   max_touchdown_foot_speed: optional, m/s: each contact point's speed relative to the CoM
#                       over the flight's last two knot intervals (the legs stop moving
#                       before the feet touch)
#   max_touchdown_turn_rate: optional, rad/s: the main angle's rate at touchdown
#   min_touchdown_shoulder_pitch: optional, rad: the shoulders' lowest pitch at touchdown
#                       (negative raises the arms forward)
#   max_touchdown_shoulder_abad: optional, rad: the shoulders' highest ab/ad at touchdown
#                       (positive spreads the arms)
#   min_flight_knee_separation: optional, m: the knees' least lateral (base-frame y) distance
#                       in flight (the model has no self-collision; see backflip)
#   min_flight_foot_separation: optional, m: the toes' and heels' least lateral distance in
#                       flight (default: the planner's min_flight_foot_separation; see backflip)
#   arm_edge_clearance: optional, m: the forearms' (URDF cylinders') least distance from the
#                       scene's box in flight (platform and table scenes; see platform_backflip)
#   flight_corrections: optional, the WBIC's flight corrections this motion uses, carried in
#                       its plan (MotionPlan.flight_corrections; the gains are config/wbic.yaml's
#                       flight.*): turn_sync (the legs follow the plan by the angle turned, not
#                       the clock: the full turns), touchdown_timing (the plan time advanced or
#                       delayed by the predicted impact capture point), landing_hip_offset (the
#                       hip pitches offset by it). None when absent.
#   stance_rotation_range: optional [low, high] rad bound on the main angle over the stance
#                       knots (a back flip bounded to [-0.8, 0.3], against its planned 75 deg
#                       forward bow, was infeasible within the torque limits)
#   crouch_flexion, liftoff_flexion, tuck_flexion, landing_flexion: leg flexion a (rad) of the
#                       reference (hip pitch -a, knee 2a, ankle -a) at mid-stance, lift-off,
#                       mid-flight and touchdown; the stance pose of every motion is a = 0.55
#   parameters:         request parameters: {name: {default, min, max, unit, sets, doc}}; 'sets'
#                       names the field above the value replaces (rotation, flight_duration,
#                       distance_x, distance_y, scene_height)
#
# Documented parameter ranges (also enforced by the service):
#   forward_jump distance 0.2-0.7 m, lateral_jump distance 0.1-0.4 m (to the left, +y),
#   platform_backflip height 0.4-0.425 m, table_jump height 0.25-0.35 m,
#   spin180 rotation 1.5-3.1416 rad, flight_duration: backflip and frontflip 0.45 s,
#   vertical_jump 0.2-0.45 s.

dt: 0.025
terminal:
  rotation_tolerance: 0.05        # rad, main angle at touchdown: target +- this
  secondary_angle_tolerance: 0.15  # rad, the two other angles at touchdown
  # m, |mean contact xy + capture_point_along_turn - capture point xy| at touchdown. The capture
  # point r + s v sqrt(h/g) of the linear inverted pendulum at the touchdown CoM height h, with
  # v = (L_c,y, -L_c,x) / (m h) of the whole body's momentum about the feet L_c (the CoM's
  # speed, the spin and the moment of the vertical fall onto feet away from under the CoM): a
  # body may arrive moving only if its feet are where the landing can stop it over them.
  # 0.005 m: 4 % of the 0.14 m foot.
  capture_point_over_feet: 0.005
  # Share of the LIP capture time sqrt(h/g) used above: 1.0, the LIP's own.
  capture_time_scale: 1.0
  # m, where a flip's touchdown capture point sits from the feet's centre along its turn's
  # direction of travel (0 for a motion without a horizontal turn): a flip's landing goes on
  # turning after the impact, and its feet come down up to 10 cm nearer its CoM than planned
  # (a touchdown 20 ms early on a 7 % faster turn, the legs still sweeping), so it touches
  # down short of the turn by about that.
  capture_point_along_turn: -0.12
  edge_margin: 0.04               # m, contacts at touchdown this far past a box edge
  # m, lowest CoM at touchdown above the landing surface. Unbounded, the back flip's plan
  # bought its 0.5 s flight by landing in a full squat (knees at their 2.82 rad limit, CoM
  # 0.28 m, the hands at the ground): the landing then has no stroke left and the arms touch.
  # 0.45 m: the stand's CoM is 0.63 m; the jumps touch down at 0.60-0.64 m and crouch ~10 cm.
  min_touchdown_com_height: 0.45

motions:
  backflip:
    sagittal_symmetry: true
    flight_corrections: [turn_sync, touchdown_timing]
    torque_margin: 0.85     # infeasible at the default 0.80 within the 0.45 s flight
    scene: flat
    sequence: yxz
    stance_duration: 0.6
    # The crouch pulls the CoM 7 cm back while it unloads (f_z 100-140 N of 206 N of weight):
    # at planner.yaml's 0.5 every contact sat on the pyramid for 0.15 s, and the WBIC's feedback
    # (its pyramid is 0.6) took the contacts to the sim's cone on a ground of friction 0.63-0.77
    # (the robustness trials' range is 0.6-1.0): those runs clipped torque on 1.7-2.7 % of the
    # take-off steps, left 1.5-2 cm behind the plan at twice its backward speed, and fell.
    # 0.4: two thirds of the trials' lowest friction, with 0.2 left to the WBIC's feedback.
    friction_coefficient: 0.4
    flight_duration: 0.45   # 0.5 needs a squat landing (min_touchdown_com_height)
    rotation: -6.283185307179586
    # Half the flips': its touchdown timing (config/wbic.yaml) moves the impact in flight.
    capture_point_along_turn: -0.06
    landing_turn: 0.2
    min_touchdown_knee_height: 0.25
    # Knees >= 0.11 m apart in flight: the thigh cylinders are 0.035 m in radius (0.07 m
    # touching) + 0.04 m for the knot spacing and the tracking error, as the feet's 0.08 m.
    # Plans with a larger landing turn or slower feet tucked forward, hip pitch
    # past -1.6 rad at ab/ad 0.6: past 90 deg of hip flexion that ab/ad brings the raised
    # thighs together; the knees crossed by 0.13 m and the sim's legs collided (FALLEN in
    # flight). The kept plan is unchanged by it (knees >= 0.158 m apart; 1e-5 rad).
    min_flight_knee_separation: 0.11
    # Toes and heels >= 0.12 m apart in flight (the planner's 0.08 for every other motion): the
    # tuck turns the feet out (hip yaw 0.8 rad, ab/ad 0.6) and brings the heels in; a heel box
    # is 0.06 x 0.04 m and its contact point 0.03 m behind the box centre, so at 46 deg of yaw
    # each heel box reaches 0.03 sin 46 + 0.02 cos 46 + 0.03 sin 46 = 0.057 m towards the other
    # foot from its point: 0.115 m between the points to touch. At 0.08 (an earlier plan,
    # 0.080 m in the tuck) the heels struck each other in the tuck in 3 of ~50 runs and, held
    # 20 ms, once read as a touchdown (LANDING upside down).
    min_flight_foot_separation: 0.12
    displacement: [-0.15, 0.0]
    displacement_tolerance: [0.2, 0.05]
    liftoff_rotation_fraction: 0.06
    crouch_flexion: 0.95
    liftoff_flexion: 0.3
    tuck_flexion: 1.3
    landing_flexion: 0.45
    parameters:
      # 0.45 s only: a longer flight needs a faster take-off than the AAKD torque margin and
      # the touchdown floors leave (AAKD at 0.5, 0.525 and 0.6 s: Infeasible_Problem_Detected),
      # and the 0.475 s plan's deeper crouch puts the forearms on the ground in take-off.
      flight_duration: {default: 0.45, min: 0.45, max: 0.45, unit: s, sets: flight_duration,
                        doc: lift-off to touchdown}
  frontflip:
    sagittal_symmetry: true
    flight_corrections: [turn_sync]
    scene: flat
    sequence: yxz
    stance_duration: 0.45
    flight_duration: 0.45   # 0.5 needs a squat landing (min_touchdown_com_height)
    rotation: 6.283185307179586
    # 15 ms knots: at 25 ms the backward-Euler push (vertical CoM acceleration 18-31 m/s^2
    # changing knot to knot) was not trackable; the robot fell a knot behind and left with
    # 0.01-0.10 of the planned 0.22 m/s forward. At 15 ms: 0.13-0.24 of 0.23 m/s, the CoM
    # 1-2 cm (not 3.5 cm) under the plan at lift-off, 8.47-8.81 of 8.51 kg m^2/s.
    dt: 0.015
    # The landing stops the 9 rad/s pitch rate of touchdown within ~50 ms: w T / 2 = 0.2 rad
    # more turn (measured: 13-17 deg past a 360 deg touchdown); touching down at 360 deg, the
    # flips went on over their toes (385-430 deg).
    landing_turn: 0.2
    displacement: [0.15, 0.0]
    displacement_tolerance: [0.2, 0.05]
    liftoff_rotation_fraction: 0.06
    crouch_flexion: 0.95
    liftoff_flexion: 0.3
    tuck_flexion: 1.3
    landing_flexion: 0.45
    parameters:
      # 0.45 s only: longer flights land over the toes in a third to a half of the perturbed
      # trials (the take-off's excess turn has longer to act; docs/results.md, parameter grid).
      flight_duration: {default: 0.45, min: 0.45, max: 0.45, unit: s, sets: flight_duration,
                        doc: lift-off to touchdown}
  spin180:
    scene: flat
    sequence: zyx
    stance_duration: 0.45
    flight_duration: 0.4
    rotation: 3.141592653589793
    displacement: [0.0, 0.0]
    displacement_tolerance: [0.06, 0.06]
    liftoff_rotation_fraction: 0.1
    crouch_flexion: 0.95
    liftoff_flexion: 0.3
    tuck_flexion: 0.7
    landing_flexion: 0.45
    parameters:
      rotation: {default: 3.141592653589793, min: 1.5, max: 3.141592653589793, unit: rad,
                 sets: rotation, doc: yaw at touchdown (+ is counter-clockwise seen from above)}
  forward_jump:
    scene: flat
    sequence: zyx
    stance_duration: 0.45
    flight_duration: 0.35
    rotation: 0.0
    displacement: [0.4, 0.0]
    displacement_tolerance: [0.02, 0.03]
    liftoff_rotation_fraction: 0.0
    crouch_flexion: 0.9
    liftoff_flexion: 0.3
    tuck_flexion: 0.7
    landing_flexion: 0.45
    parameters:
      # To 0.7 m, the farthest the closed-loop grid has run (docs/results.md, parameter grid).
      distance: {default: 0.4, min: 0.2, max: 0.7, unit: m, sets: distance_x,
                 doc: forward displacement of the landing spot (feet)}
  lateral_jump:
    scene: flat
    sequence: zyx
    stance_duration: 0.45
    flight_duration: 0.35
    rotation: 0.0
    displacement: [0.0, 0.3]
    displacement_tolerance: [0.03, 0.02]
    liftoff_rotation_fraction: 0.0
    crouch_flexion: 0.9
    liftoff_flexion: 0.3
    tuck_flexion: 0.7
    landing_flexion: 0.45
    parameters:
      distance: {default: 0.3, min: 0.1, max: 0.4, unit: m, sets: distance_y,
                 doc: leftward (+y) displacement of the landing spot (feet)}
  platform_backflip:
    sagittal_symmetry: true
    flight_corrections: [turn_sync, landing_hip_offset]
    scene: platform
    sequence: yxz
    stance_duration: 0.45
    flight_duration: 0.5
    rotation: -6.283185307179586
    # 0.6 m back: at 0.4 m the landing's arm swing struck the platform's back edge (-0.12 m).
    displacement: [-0.6, 0.0]
    # Unbounded, the plan touched down with the knees 0.17 m up (feet 12 cm behind the CoM
    # for the turn) and the shins struck the ground 8 ms after the feet. 0.25 m: the stand's
    # knees are 0.30 m up; the flat back flip cannot meet it within its 0.45 s flight.
    min_touchdown_knee_height: 0.25
    # The landing's approach (docs/control_equations.md, take-off plan). Unbounded, the plan kicked
    # the legs out of the tuck in its last knot (feet 7-10 m/s down, 4-5 m/s along, relative to the
    # CoM): the robot touched down 20-30 ms late with its feet sweeping, they slid 9-18 cm towards
    # the CoM, and the flip went on to -291..-502 deg. At 2 m/s over the last two
    # knot intervals the feet land where planned and stay; bounding the feet alone, the plan
    # held the legs still under a torso whipping at 15 rad/s (-470 deg, hips at their 68 N m
    # peak), hence the turn rate too (8 rad/s: infeasible).
    max_touchdown_foot_speed: 2.0
    max_touchdown_turn_rate: 10.0
    # Touch down 0.4 rad short: the landing turns the torso on, past the touchdown, by the
    # hips' give (with 20 ms knots a flip touching down 0.3 rad short ended at -330..-382 deg,
    # 0.4 short at -339..-427, touching down at the full turn at -471..-478).
    landing_turn: 0.4
    dt: 0.02                # 20 ms knots: at 15 ms it does not solve (IPOPT: infeasible)
    # Arms at touchdown no more than 0.8 rad raised forward: unbounded the plan landed them
    # raised 1.3-1.6 rad, and the landing's swing put the hands on the platform's top 0.15 s
    # after touchdown (FALLEN). At -0.5 the arms went out sideways
    # (ab/ad 1.5 rad) and the flips over-rotated (-415..-429 deg).
    min_touchdown_shoulder_pitch: -0.8
    # Forearms 5 cm clear of the platform in flight. Unbounded, the plan's arm
    # swing into the landing posture passed 4.3 cm from the platform's back edge 20 ms before
    # touchdown; flips turning as planned or later (the flight follows the turn) swept a
    # forearm into the edge. 3 cm did not change the plan; at 5 cm the plan spread the arms
    # at touchdown (ab/ad 1.0-1.2 rad against 0.49) and the landing's arm swing brought them
    # down on the platform's back face 60-80 ms after touchdown, hence the ab/ad bound:
    # 0.5 rad, the unbounded plan's own.
    arm_edge_clearance: 0.05
    max_touchdown_shoulder_abad: 0.5
    torque_margin: 0.85     # as the back flip (at 0.80 it lands and falls on its back)
    # 10 N per point in stance (the planner's default is the paper's f_z >= 0): closed loop,
    # the flip then turns -359 deg, lands and stands (0.15 m short of its spot: the feet slide
    # forward on the toes at touchdown); unfloored it turned -351 deg, stood on its toes for
    # 1 s and fell forward. The flat back flip's plan does not solve in 120 s with the floor.
    min_contact_force: 10.0
    displacement_tolerance: [0.15, 0.05]
    liftoff_rotation_fraction: 0.06
    crouch_flexion: 0.95
    liftoff_flexion: 0.3
    tuck_flexion: 1.3
    landing_flexion: 0.45
    parameters:
      # From 0.4 m: a lower box leaves the same flight less fall to turn in, so it needs a
      # faster take-off (AAKD at 0.3 and 0.35 m: Infeasible_Problem_Detected after 258 and 686
      # iterations; 0.2 m: no plan in 120 s of CPU, 401 iterations; 0.4 and 0.5 m plan).
      # To 0.425 m: from 0.45 m the longer fall over-turns the flip (-410..-450 deg) in a third
      # or more of the perturbed trials (docs/results.md, parameter grid).
      height: {default: 0.4, min: 0.4, max: 0.425, unit: m, sets: scene_height,
               doc: platform height; lands on the ground behind it}
  table_jump:
    scene: table
    sequence: zyx
    stance_duration: 0.45
    flight_duration: 0.4
    rotation: 0.0
    displacement: [0.45, 0.0]
    displacement_tolerance: [0.06, 0.03]
    liftoff_rotation_fraction: 0.0
    crouch_flexion: 0.9
    liftoff_flexion: 0.3
    tuck_flexion: 0.9
    landing_flexion: 0.45
    parameters:
      # From 0.25 m: below it the shorter climb leaves with 0.6-0.8 kg m^2/s more backward
      # turn than planned and the robot lands leaning back and falls off (docs/results.md).
      height: {default: 0.25, min: 0.25, max: 0.35, unit: m, sets: scene_height,
               doc: table height; lands on top of it, front edge 0.25 m ahead}
  vertical_jump:
    scene: flat
    sequence: zyx
    stance_duration: 0.4
    flight_duration: 0.3
    rotation: 0.0
    displacement: [0.0, 0.0]
    displacement_tolerance: [0.02, 0.02]
    liftoff_rotation_fraction: 0.0
    crouch_flexion: 0.9
    liftoff_flexion: 0.3
    tuck_flexion: 0.6
    landing_flexion: 0.45
    parameters:
      flight_duration: {default: 0.3, min: 0.2, max: 0.45, unit: s, sets: flight_duration,
                        doc: lift-off to touchdown}
