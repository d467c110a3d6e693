# Actuator and battery model of the MIT Humanoid (paper Section II-B/C, eq. (1)-(5), Tables I-II,
# Fig. 4). Read by humanoid_actuators (ActuatorModel, Battery); validated when a model is built.
# Units are in the key names. Motor constants are motor side (before the gearbox); torques,
# inertias, damping and friction are at the module output (the 6:1 gearbox), and the belt stage of
# each joint scales them to the joint.
#
# ---- Targets (paper) ---------------------------------------------------------------------------
#   module  max torque  no-load speed @ 60 V  (module output)
#   U10     33.6 N m    55 rad/s   -> motor 330 rad/s (x6)
#   U12     68.0 N m    45 rad/s   -> motor 270 rad/s
#   joints: knee U12 + 2:1 belt -> 136 N m / 22.5 rad/s; ankle, elbow U10 + 1.555:1 belt
#   (6 x 1.555 = 9.33) -> 52.25 N m / 35.4 rad/s (tables: 52.2 / 35); others 6:1 as the module.
#   Fig. 4 / text: the U10 torque-current curve saturates near 31 N m; the U12 reaches the
#   gearbox's 68 N m before saturating. Torque-speed: flat to a knee, then down to zero.
#
# ---- Derivation ----------------------------------------------------------------------------------
# Phase-voltage limit: V_max = V_bus / sqrt(3) = 34.641 V at 60 V (space-vector modulation: the
#   largest undistorted phase amplitude; |v_dq| is that amplitude in the amplitude-invariant dq
#   frame in which tau = 3/2 p lambda i_q holds).
# Pole pairs p: U10 20, U12 21 (36-slot stators with 40 / 42 magnets, usual for these frame
#   sizes; the Mini Cheetah motor has 21). Only p*lambda and p*L enter the limits, so p itself is
#   cosmetic.
# Flux linkage from the no-load speed (i_q = 0: |v| = w_e lambda, w_e = p w_motor):
#   w_nl,motor p lambda = V_max  =>  lambda = V_max / (p w_nl,motor)
#   U10: 34.641 / (20 x 330) = 5.2486e-3 Wb    U12: 34.641 / (21 x 270) = 6.1095e-3 Wb
#   k_t = 3/2 p lambda: U10 0.15746 N m/A (0.94475 at the output), U12 0.19245 (1.1547 output).
# U12 max torque: gearbox limit 68 N m, reached at 68 / 1.1547 = 58.9 A while the curve is still
#   linear. Driver limit 60 A (just above, so the gearbox binds: 60 A would give 69.3 N m).
# U10 max torque vs saturation (the reconciliation): the curve is linear with k_t up to the
#   saturation current i_sat = 31 / 0.94475 = 32.81 A (31.0 N m: "saturates near 31 N m"), and
#   above it the incremental torque constant falls to r k_t. The driver limit of 40 A (the Mini
#   Cheetah driver's; beyond saturation more current buys little torque for a lot of I^2 R) then
#   gives 33.6 N m when r = (33.6 - 31.0) / (0.94475 x (40 - 32.81)) = 0.383. r = 0.385 puts the
#   curve at 33.61 N m at 40 A, so the 33.6 N m rating of Table II (taken as the gearbox limit)
#   binds, a few tenths of an ampere below 40 A. The tables' 33.6 is the module's maximum torque
#   (tested at 3 %); 31 N m is where the torque-current curve bends (tested at 3 %).
# Stator resistance R_s sets where the flat part ends. The Mini Cheetah (R 0.173 ohm, 40 A, 24 V:
#   R I / V_max = 6.9 / 13.9 = 0.50) has its knee near half the no-load speed; the same ratio here:
#   U10: R = 0.40 ohm (R I = 16.0 V = 0.46 V_max) -> knee at 0.52 of the no-load speed;
#   U12: R = 0.26 ohm (R I = 15.3 V = 0.44 V_max at 58.9 A) -> knee at 0.52.
#   Scaling check: the windings have ~2-3x the Mini Cheetah's k_t, so ~5x its resistance for the
#   same copper, divided by the larger frames' copper area: a few tenths of an ohm.
# Inductance L_q = L_d (surface magnets): U10 45 uH, U12 55 uH; Mini Cheetah 57 uH, same order.
#   Kept small enough that the speed-inductance drop w_e L I at the no-load speed and peak current
#   (U10 6600 x 45e-6 x 40 = 11.9 V, U12 5670 x 55e-6 x 58.9 = 18.4 V) stays well under V_max, so
#   the curve falls nearly linearly from the knee, as in Fig. 4.
# Motor efficiency eta (eq. (4), "found from stator resistance"): copper loss 3/2 R i^2 against
#   mechanical power at mid-envelope, half the peak current and half the no-load speed:
#   U10: 3.15 N m x 165 rad/s = 519 W, loss 1.5 x 0.40 x 20^2 = 240 W -> 0.68;
#   U12: 5.67 N m x 135 rad/s = 765 W, loss 1.5 x 0.26 x 29.4^2 = 338 W -> 0.69;
#   eta = 0.70 (rounded; driver and iron losses are not in it, nor is stall copper loss).
# Battery R_b: a 60 V, 3 Ah pack is one string of ~15 cells of 3 Ah, ~8-10 mOhm each, plus
#   wiring and connectors: 0.15 ohm. Then eq. (5) can deliver at most 60^2 / (4 x 0.15) = 6 kW,
#   which is exactly the point where the bus reaches the 30 V floor.
# Damping and friction (at the module output): the MIT Mini Cheetah simulator uses 0.01 N m s/rad
#   and 0.2 N m for its 17 N m module; scaled roughly with torque: U10 0.02 / 0.35, U12 0.04 /
#   0.7. (Damping at the no-load speed: U10 1.1 N m, 3 % of its peak.) Belt joints: damping x belt^2,
#   Coulomb friction x belt (reflected like inertia and torque).
# Reflected inertia: Table II output inertia at the module output (U10 0.0023, U12 0.02 kg m^2),
#   x belt^2 at the joint: knee 0.08, ankle/elbow 0.0023 x 1.555^2 = 0.00556 kg m^2.

motor_efficiency: 0.70
# Velocity over which the Coulomb friction sign is smoothed (tanh) in friction_torque().
coulomb_velocity_scale_rad_s: 0.05

battery:
  full_voltage_v: 60.0
  floor_fraction: 0.5          # the bus may never sag below 50 % of full charge: 30 V
  internal_resistance_ohm: 0.15

modules:
  U10:
    gear_ratio: 6.0
    pole_pairs: 20
    flux_linkage_wb: 5.2486e-3
    phase_resistance_ohm: 0.40
    inductance_h: 45.0e-6
    current_limit_a: 40.0
    saturation_current_a: 32.81
    saturated_slope_ratio: 0.385
    gearbox_torque_limit_nm: 33.6
    output_inertia_kgm2: 0.0023
    damping_nms_per_rad: 0.02
    coulomb_friction_nm: 0.35
  U12:
    gear_ratio: 6.0
    pole_pairs: 21
    flux_linkage_wb: 6.1095e-3
    phase_resistance_ohm: 0.26
    inductance_h: 55.0e-6
    current_limit_a: 60.0
    saturation_current_a: null   # no saturation below the current limit (Fig. 4)
    saturated_slope_ratio: 1.0   # unused without saturation
    gearbox_torque_limit_nm: 68.0
    output_inertia_kgm2: 0.02
    damping_nms_per_rad: 0.04
    coulomb_friction_nm: 0.7

# Every joint of humanoid_description.joints.JOINT_NAMES: its module and the belt after it.
joints:
  left_hip_yaw: {module: U10, belt_ratio: 1.0}
  left_hip_abad: {module: U10, belt_ratio: 1.0}
  left_hip_pitch: {module: U12, belt_ratio: 1.0}
  left_knee: {module: U12, belt_ratio: 2.0}
  left_ankle: {module: U10, belt_ratio: 1.555}
  right_hip_yaw: {module: U10, belt_ratio: 1.0}
  right_hip_abad: {module: U10, belt_ratio: 1.0}
  right_hip_pitch: {module: U12, belt_ratio: 1.0}
  right_knee: {module: U12, belt_ratio: 2.0}
  right_ankle: {module: U10, belt_ratio: 1.555}
  left_shoulder_pitch: {module: U10, belt_ratio: 1.0}
  left_shoulder_abad: {module: U10, belt_ratio: 1.0}
  left_elbow: {module: U10, belt_ratio: 1.555}
  right_shoulder_pitch: {module: U10, belt_ratio: 1.0}
  right_shoulder_abad: {module: U10, belt_ratio: 1.0}
  right_elbow: {module: U10, belt_ratio: 1.555}
