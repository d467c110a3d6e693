# Parameters of sim_node (ROS 2 parameter file).
sim_node:
  ros__parameters:
    use_sim_time: false          # the sim owns the clock: it publishes /clock
    scene: flat                  # flat | platform | table
    scene_height: 0.0            # m; 0 = the scene's default (platform 0.4, table 0.25)
    initial_pose: stand          # stand | crouch
    # Physics at 1 kHz: two physics steps per 500 Hz control tick; joint PD + feed-forward and
    # the actuator/battery clip are evaluated at every physics step, as the drivers do.
    physics_rate_hz: 1000.0
    control_rate_hz: 500.0       # the paper's control rate
    # /clock rate (every 5th tick at 100 Hz; <= control_rate_hz). The controllers and the
    # phase machine run on the states' stamps; /clock drives the sim-time nodes' timers,
    # their "now" for staleness checks, log stamps and the plan's stamp. 10 ms resolution
    # is ample for those, and each sample cost every sim-time node a decode.
    clock_rate_hz: 100.0
    lock_step: true              # advance a tick when its command arrives
    command_timeout_s: 0.5       # wall time to wait for a tick's command before advancing
    real_time_factor: 1.0        # free-running mode only
    no_command_damping_s: 0.05   # sim time without a command before the joints are damped
    damping_kd: 1.0              # N m s/rad of the damping mode
    actuator_config: ''          # '' = config/actuators.yaml
    actuator_plugin: true        # clip torques to the actuator/battery model every step
    ground_friction: 0.8         # Coulomb friction of every surface
    seed: 0
    # Robustness trials: sim-only perturbations the controllers are not told about.
    perturb: false
    perturb_mass_scale: 0.05     # link masses x U(0.95, 1.05)
    perturb_friction_min: 0.6
    perturb_friction_max: 1.0
    perturb_joint_noise: 0.0     # rad std on published joint angles
    perturb_contact_jitter_s: 0.0

# The perturbed trial of scripts/run_motion.sh --perturb and scripts/closed_loop.py --perturb
# (robustness.sh): sim_node's values it changes. No node has this name (ROS passes it to none).
perturbed_trial:
  ros__parameters:
    perturb: true
    perturb_joint_noise: 0.002      # rad std on the measured joint angles
    perturb_contact_jitter_s: 0.004 # s of contact-flag timing jitter (2 ticks)
