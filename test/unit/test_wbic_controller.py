"""The per-phase controller (ROS-free): commands per phase and every safety case -> damping."""
import dataclasses
import os

import numpy as np
import pinocchio as pin
import pytest

from humanoid_description.joints import JOINT_NAMES
from humanoid_description.model import load_pinocchio_model
from humanoid_description.poses import base_height_on_surface, pose_joint_positions
from humanoid_description import phases as pm
from humanoid_wbic.config import DEFAULTS, controller_config, load_config_file
from humanoid_wbic.controller import MODE_DAMPING, MODE_TRACK, StateData, WbicController
from humanoid_wbic.force_qp import QpError
from humanoid_wbic.references import TURN_SYNC, MpcData, PlanData
from humanoid_wbic.robot_dynamics import state_from_world_twist

ROOT = os.path.abspath(os.path.join(os.path.dirname(__file__), '..', '..'))


@pytest.fixture(scope='module')
def model():
    return load_pinocchio_model(armature=np.full(16, 0.01))


@pytest.fixture
def controller(model):
    return WbicController(model, load_config_file(os.path.join(ROOT, 'config', 'wbic.yaml')))


def stand_state(model, stamp=1.0):
    qj = pose_joint_positions('stand')
    return StateData(stamp, np.array([0.0, 0.0, base_height_on_surface(model, qj)]),
                     np.array([0.0, 0.0, 0.0, 1.0]), np.zeros(3), np.zeros(3), qj.copy(),
                     np.zeros(16), (True,) * 4)


def static_plan(controller, state):
    controller.dyn.update(np.r_[state.base_position, state.base_quat, state.joint_position],
                          np.zeros(22))
    k = 5
    points = controller.dyn.contact_positions()
    force = np.zeros((k, 4, 3))
    force[:, :, 2] = controller.dyn.mass * 9.81 / 4
    return PlanData('forward_jump', np.linspace(0, 0.4, k), np.tile([0, 0, 0, 1.0], (k, 1)),
                    np.zeros((k, 3)), np.tile(state.joint_position, (k, 1)), np.zeros((k, 16)),
                    np.tile(controller.dyn.com, (k, 1)), np.zeros((k, 3)), np.zeros((k, 3)),
                    np.zeros((k, 3)), np.tile(points, (k, 1, 1)), force, np.ones((k, 4), bool),
                    0.4, 0.7, pose_joint_positions('crouch'), pose_joint_positions('stand'),
                    np.array([0, 0, 0, 1.0]))


def test_config_file_and_checks():
    config = load_config_file(os.path.join(ROOT, 'config', 'wbic.yaml'))
    # No centroidal task with the feet down: only the light arms could serve it.
    assert config.phases['landing'].tasks == ('foot_position', 'body_orientation',
                                              'com_position', 'joint_posture')
    assert config.torque_relaxation_weight > 0.0
    assert controller_config({'torque_relaxation_weight': 0.0}).torque_relaxation_weight is None
    with pytest.raises(ValueError, match='unknown task'):
        controller_config({'stand.tasks': ['dance']})
    with pytest.raises(ValueError, match='stand.joint_kp'):
        controller_config({'stand.joint_kp': [-1.0] * 16})
    with pytest.raises(ValueError, match='unknown WBIC parameters'):
        controller_config({'nonsense': 1.0})
    assert set(DEFAULTS) >= {'stand.tasks', 'mu', 'damping_kd'}
    # The flight's hip offset: which motions use it is the plan's (the motion library's), not
    # a parameter of the WBIC; its bad values are refused by name.
    for name in ('flight.landing_hip_offset.motions', 'flight.touchdown_timing.motions',
                 'flight.turn_sync_min_angle'):
        with pytest.raises(ValueError, match='unknown WBIC parameters'):
            controller_config({name: ['']})
    for name, value in (('offset_rate', 0.0), ('max_offset_rad', -0.1),
                        ('gain_rad_per_m', float('nan')), ('window_s', 0.2),
                        ('target_m', float('inf'))):
        with pytest.raises(ValueError, match=f'landing_hip_offset.{name}'):
            controller_config({f'flight.landing_hip_offset.{name}': value})


def test_stand_tracks_with_finite_torques_inside_limits(controller, model):
    state = stand_state(model)
    command = controller.compute(state, 1.0)
    assert command.mode == MODE_TRACK, command.reason
    assert np.all(np.isfinite(command.tau_ff)) and np.abs(command.tau_ff).max() < 60.0
    assert np.all(command.q_des >= model.lowerPositionLimit[7:])
    assert np.all(command.q_des <= model.upperPositionLimit[7:])
    forces = controller.last_result.reaction_force
    assert abs(forces[:, 2].sum() - controller.dyn.mass * 9.81) < 5.0   # holds the weight


def test_takeoff_follows_plan_and_flight_follows_the_plan_joints(controller, model):
    state = stand_state(model)
    controller.set_plan(static_plan(controller, state))
    controller.set_phase(pm.TAKEOFF, 0.9, 'forward_jump')
    command = controller.compute(state, 1.0)
    assert command.mode == MODE_TRACK and command.source == 'wbic/TAKEOFF', command.reason
    controller.set_phase(pm.FLIGHT, 1.0, 'forward_jump')
    command = controller.compute(state, 1.0)
    # At rest and with no planned acceleration, free fall needs no joint torque (uniform
    # gravity makes none inside the body): the inverse-dynamics feed-forward is zero.
    assert command.mode == MODE_TRACK and np.allclose(command.tau_ff, 0.0, atol=1e-6)
    # The plan's joints at the re-based plan time (past its end: its last knot), torso on plan.
    plan_joints = np.clip(state.joint_position, model.lowerPositionLimit[7:],
                          model.upperPositionLimit[7:])
    assert np.allclose(command.q_des, plan_joints)
    # A torso pitched 0.1 rad nose-down: the hips swing the feet forward, more than the 0.1 rad
    # of the attitude alone (the torso's CoM leans ahead of the hips), so that at the commanded
    # joints each foot is back at the plan's horizontal offset from the CoM.
    pitched = dataclasses.replace(state, base_quat=np.array([0.0, np.sin(0.05), 0.0,
                                                             np.cos(0.05)]))
    command = controller.compute(pitched, 1.0)
    hips = [JOINT_NAMES.index('left_hip_pitch'), JOINT_NAMES.index('right_hip_pitch')]
    assert np.all(command.q_des[hips] < plan_joints[hips] - 0.1)
    q = np.concatenate([pitched.base_position, pitched.base_quat, command.q_des])
    com, feet, _ = controller.dyn.placement_at(q, [])
    q_plan = np.concatenate([state.base_position, state.base_quat, plan_joints])
    com_plan, feet_plan, _ = controller.dyn.placement_at(q_plan, [])
    assert np.allclose((feet - com)[:, :2], (feet_plan - com_plan)[:, :2], atol=0.01)


def test_takeoff_with_every_sensor_open_keeps_the_plans_joint_rates(controller, model):
    # In the last push a rocking foot can open all four sensors for a tick. The joint PD that
    # then stands in for the QP follows the plan's joint rates: a zero rate reference would
    # brake every joint that the push is driving (kd x speed), for nothing.
    state = stand_state(model)
    plan = static_plan(controller, state)
    rates = np.linspace(-3.0, 3.0, len(JOINT_NAMES))
    controller.set_plan(dataclasses.replace(plan, joint_velocity=np.tile(rates, (5, 1))))
    controller.set_phase(pm.TAKEOFF, 0.6, 'forward_jump')
    released = controller.config.takeoff_release_s
    now = 0.6 + plan.liftoff_time - 0.5 * released     # inside the release window
    airborne = dataclasses.replace(state, stamp=now, foot_contact=(False,) * 4)
    command = controller.compute(airborne, now)
    assert command.source == 'wbic/TAKEOFF: no contact, joint PD', command.reason
    assert np.allclose(command.qd_des, rates)
    assert np.allclose(command.tau_ff, 0.0)


def test_take_off_announced_ahead_starts_at_its_start_not_on_arrival(controller, model):
    # The phase manager publishes TAKEOFF takeoff_lead_s before its start; in the graph it
    # arrives 1-2 ticks after the state that caused it. Until the start the controller must do
    # what it did before, so that the arrival tick does not change the motion.
    plan = static_plan(controller, stand_state(model))
    reference = WbicController(model, controller.config)
    commands = {}
    for ctrl in (controller, reference):
        ctrl.set_plan(plan)
        ctrl.set_phase(pm.STAND, 0.0)
        ctrl.compute(stand_state(model, 0.998), 0.998)
    controller.set_phase(pm.TAKEOFF, 1.004, 'forward_jump')
    for name, ctrl in (('announced', controller), ('not yet', reference)):
        commands[name] = [ctrl.compute(stand_state(model, t), t) for t in (1.0, 1.002)]
    for announced, not_yet in zip(commands['announced'], commands['not yet']):
        assert announced.source == not_yet.source == 'wbic/STAND'
        assert np.array_equal(announced.tau_ff, not_yet.tau_ff)
        assert np.array_equal(announced.q_des, not_yet.q_des)
    assert controller.phase == pm.STAND
    command = controller.compute(stand_state(model, 1.004), 1.004)
    assert command.source == 'wbic/TAKEOFF', command.reason
    assert controller.phase == pm.TAKEOFF and controller.phase_start == pytest.approx(1.004)
    # A phase whose start has passed (every switch but the take-off) is entered at once.
    controller.set_phase(pm.FLIGHT, 1.003, 'forward_jump')
    assert controller.phase == pm.FLIGHT


def test_landing_tracks_mpc_forces(controller, model):
    state = stand_state(model)
    controller.set_phase(pm.LANDING, 0.9, 'forward_jump')
    controller.compute(state, 0.9)           # grace: weight split
    x = np.zeros(12)
    x[3:6] = controller.dyn.com
    force = np.zeros((15, 4, 3))
    force[:, :, 2] = 60.0
    controller.set_mpc(MpcData(0.95, 0.1, [True] * 4, force, np.tile(x, (16, 1))))
    command = controller.compute(state, 1.0)
    assert command.mode == MODE_TRACK and command.source == 'wbic/LANDING', command.reason
    assert np.allclose(controller.last_result.reaction_force[:, 2], 60.0, atol=15.0)


def test_landing_does_not_swing_the_arms_for_the_bodys_momentum(model):
    """Feet down, the MPC asking the body to pitch at 6 rad/s: the orientation task turns the
    body through the forces; with no centroidal task (config/wbic.yaml) nothing asks the
    0.2 kg arms to cancel the momentum error, and their torques stay small. With the paper's
    centroidal task back in the landing, they are driven past their actuators' limits."""
    from humanoid_actuators import load_default_model
    actuators = load_default_model()
    arms = [j for j, name in enumerate(JOINT_NAMES) if 'shoulder' in name or 'elbow' in name]
    state = stand_state(model)

    def arm_torques(**params):
        controller = WbicController(model, controller_config(params), actuators)
        controller.set_phase(pm.LANDING, 0.9, '')
        controller.dyn.update(np.r_[state.base_position, state.base_quat,
                                    state.joint_position], np.zeros(22))
        x = np.zeros(12)
        x[3:6] = controller.dyn.com
        x[7] = -6.0                        # a flip touches down turning at ~9 rad/s
        force = np.zeros((15, 4, 3))
        force[:, :, 2] = 52.0
        controller.set_mpc(MpcData(0.95, 0.1, [True] * 4, force, np.tile(x, (16, 1))))
        command = controller.compute(state, 1.0)
        assert command.mode == MODE_TRACK, command.reason
        # What the sim's PD + feed-forward law asks at this (still) state, before its clip.
        asked = (command.tau_ff + command.kp * (command.q_des - state.joint_position)
                 + command.kd * command.qd_des)
        return np.abs(asked[arms])

    assert arm_torques().max() < 2.0
    paper = ['foot_position', 'body_orientation', 'centroidal_momentum', 'com_position',
             'joint_posture']
    peak = actuators.peak_torque[arms]
    assert np.any(arm_torques(**{'landing.tasks': paper, 'torque_relaxation_weight': 0.0})
                  > peak)
    # The torque rows, met by giving up arm acceleration, hold them inside 95 % of the peak.
    assert np.all(arm_torques(**{'landing.tasks': paper}) <= 0.95 * peak + 1e-6)


def test_plan_sample_is_backward_euler(controller, model):
    """Positions interpolate; velocities, forces and contact flags are the knot ending the
    interval (its values act over (t_{k-1}, t_k]), so no force leaks past the lift-off. The
    CoM velocity ramps (v_{k-1} + a_k s: what those forces make); in flight the CoM follows
    the exact ballistic path (the planner's trapezoid on r)."""
    plan = static_plan(controller, stand_state(model))
    plan.contact_force[2:, :, 2] = np.arange(3)[:, None] * 10.0 + 100.0   # 100, 110, 120 N
    plan.com_velocity[:, 2] = np.arange(5) * 1.0
    plan.com_position[:, 2] = np.arange(5) * 0.1
    plan.com_acceleration[4, 2] = -9.81
    plan.in_contact[4] = False
    sample = plan.sample(0.25)                      # inside (0.2, 0.3]: knot 3
    assert np.allclose(sample.contact_force[:, 2], 110.0)
    assert sample.joint_velocity == pytest.approx(plan.joint_velocity[3])
    assert sample.com_velocity[2] == pytest.approx(2.5)
    assert sample.com_position[2] == pytest.approx(0.25)
    flight = plan.sample(0.35)                      # inside (0.3, 0.4]: knot 4, no contact
    assert flight.com_velocity[2] == pytest.approx(3.0 - 9.81 * 0.05)
    assert flight.com_position[2] == pytest.approx(0.3 + 3.0 * 0.05 - 0.5 * 9.81 * 0.05 ** 2)
    assert sample.in_contact.all()
    assert not plan.sample(0.31).in_contact.any()   # past the last stance knot: flight
    assert plan.sample(0.2).com_velocity[2] == pytest.approx(2.0)   # on a knot: that knot


def test_plan_accelerations_are_backward_differences(controller, model):
    """The take-off tasks' feed-forward: knot k's acceleration over (t_{k-1}, t_k]."""
    plan = static_plan(controller, stand_state(model))
    plan.base_angular_velocity[:, 2] = np.arange(5) * 2.0      # 20 rad/s^2 at dt 0.1
    plan.joint_velocity[:, 3] = np.arange(5) ** 2 * 1.0
    plan.__post_init__()
    sample = plan.sample(0.25)                      # knot 3
    assert sample.angular_acceleration[2] == pytest.approx(20.0)
    assert sample.joint_acceleration[3] == pytest.approx((9.0 - 4.0) / 0.1)
    assert np.allclose(plan.sample(0.0).joint_acceleration, 0.0)


def test_landing_holds_only_points_that_are_down(controller, model):
    """The MPC's full contact set, minus points whose sensor has been open for longer than
    landing_contact_hold_s: those get a foot task to the ground, and no force."""
    state = stand_state(model)
    controller.set_phase(pm.LANDING, 0.9, 'forward_jump')
    x = np.zeros(12)
    force = np.zeros((15, 4, 3))
    force[:, :, 2] = 50.0
    controller.dyn.update(np.r_[state.base_position, state.base_quat, state.joint_position],
                          np.zeros(22))
    x[3:6] = controller.dyn.com
    controller.set_mpc(MpcData(0.95, 0.1, [True] * 4, force, np.tile(x, (16, 1))))
    right_up = dataclasses.replace(state, foot_contact=(True, True, False, False))
    controller.compute(dataclasses.replace(right_up, stamp=0.95), 0.95)
    assert controller.last_result.contact_indices == (0, 1)
    # A heel that opens for one tick is still held.
    heel_bounce = dataclasses.replace(state, foot_contact=(True, False, True, True), stamp=1.0)
    controller.compute(dataclasses.replace(state, stamp=0.99), 0.99)
    controller.compute(heel_bounce, 1.0)
    assert controller.last_result.contact_indices == (0, 1, 2, 3)


@pytest.mark.parametrize('case,reason', [
    ('nan', 'bad robot state'),
    ('stale', 'stale robot state'),
    ('phase_damping', 'phase DAMPING'),
    ('phase_fallen', 'phase FALLEN'),
    ('no_plan', 'no plan in TAKEOFF'),
    ('wrong_plan', "TAKEOFF of 'backflip' but the plan is for 'forward_jump'"),
    ('no_mpc', 'LANDING with no MPC solution'),
    ('old_mpc', 'LANDING: MPC solution'),
    ('qp', 'QP failure'),
])
def test_safety_cases_land_in_damping(controller, model, case, reason, monkeypatch):
    state = stand_state(model)
    now = 1.0
    if case == 'nan':
        state.joint_velocity[3] = np.nan
    elif case == 'stale':
        now = 1.021
    elif case == 'phase_damping':
        controller.set_phase(pm.DAMPING, 0.5)
    elif case == 'phase_fallen':
        controller.set_phase(pm.FALLEN, 0.5)
    elif case == 'no_plan':
        controller.set_phase(pm.TAKEOFF, 0.5, 'backflip')
    elif case == 'wrong_plan':
        controller.set_plan(static_plan(controller, state))
        controller.set_phase(pm.TAKEOFF, 0.5, 'backflip')
    elif case == 'no_mpc':
        controller.set_phase(pm.LANDING, 0.9)
    elif case == 'old_mpc':
        controller.set_phase(pm.LANDING, 0.5)
        controller.set_mpc(MpcData(0.6, 0.1, [True] * 4, np.zeros((15, 4, 3)),
                                   np.zeros((16, 12))))
    elif case == 'qp':
        def fail(*args, **kwargs):
            raise QpError('OSQP status primal infeasible')
        monkeypatch.setattr(controller.solver.qp, 'solve', fail)
    command = controller.compute(state, now)
    assert command.mode == MODE_DAMPING
    assert command.reason.startswith(reason), command.reason
    assert np.all(command.kp == 0.0) and np.all(command.kd > 0.0)
    assert np.all(np.isfinite(command.q_des))


def test_commanded_positions_clipped_to_joint_ranges(controller, model):
    state = stand_state(model)
    knee = 3
    state.joint_position[knee] = model.upperPositionLimit[7 + knee] - 0.01
    plan = static_plan(controller, stand_state(model))
    plan.joint_position[:, knee] = 3.5                   # beyond the knee's 3 rad
    plan.flight_joint_position[knee] = 3.5
    controller.set_plan(plan)
    for phase in (pm.TAKEOFF, pm.FLIGHT):
        controller.set_phase(phase, 0.9, 'forward_jump')
        command = controller.compute(state, 1.0)
        assert command.mode == MODE_TRACK, command.reason
        assert command.q_des[knee] <= model.upperPositionLimit[7 + knee] + 1e-12


def test_stand_crouch_reference_is_rate_limited(model):
    config = load_config_file(os.path.join(ROOT, 'config', 'wbic.yaml'))
    controller = WbicController(model, config)
    state = stand_state(model)
    controller.compute(state, 1.0)
    controller.configure(controller_config({'stand.com_height': -0.05}))
    heights = []
    for k in range(1, 6):
        controller.compute(state, 1.0 + 0.002 * k)
        heights.append(controller.tasks['com_position'].position_desired[2])
    assert np.allclose(np.diff(heights), -0.05 * 0.002, atol=1e-9)


def twisted_stand_state(model, twist, stamp=1.0):
    """The stand pose with the base turned by twist (rad) about z over feet that stay put
    (the hip yaws turn them back; the right yaw axis is the left's mirrored), as a landing that
    kept turning the body leaves it."""
    state = stand_state(model, stamp)
    qj = state.joint_position.copy()
    qj[JOINT_NAMES.index('left_hip_yaw')] = twist
    qj[JOINT_NAMES.index('right_hip_yaw')] = -twist
    quat = pin.Quaternion(pin.rpy.rpyToMatrix(0.0, 0.0, twist)).coeffs()   # x, y, z, w
    return dataclasses.replace(state, base_quat=np.asarray(quat), joint_position=qj)


def test_stand_turns_the_body_square_over_the_feet_at_its_rate(model):
    config = load_config_file(os.path.join(ROOT, 'config', 'wbic.yaml'))
    controller = WbicController(model, config)
    twist, dt = 0.25, 0.002
    rate = config.stand_yaw_rate
    assert rate > 0.0
    yaws = []
    for k in range(6):
        command = controller.compute(twisted_stand_state(model, twist, 1.0 + dt * k), 1.0 + dt * k)
        assert command.mode == MODE_TRACK, command.reason
        desired = controller.tasks['body_orientation'].rotation_desired
        yaws.append(np.arctan2(desired[1, 0], desired[0, 0]))
    # From the body's heading at the entry toward the feet's (0), rate-limited.
    assert yaws[0] == pytest.approx(twist, abs=1e-9)
    assert np.allclose(np.diff(yaws), -rate * dt, atol=1e-9)
    assert controller.tasks['body_orientation'].angular_velocity_desired[2] == pytest.approx(
        -rate)


def test_stand_holds_its_heading_with_a_foot_lifted(model):
    config = load_config_file(os.path.join(ROOT, 'config', 'wbic.yaml'))
    controller = WbicController(model, config)
    twist, dt = 0.25, 0.002
    for k in range(4):
        state = dataclasses.replace(twisted_stand_state(model, twist, 1.0 + dt * k),
                                    foot_contact=(True, True, False, False))
        controller.compute(state, 1.0 + dt * k)
        desired = controller.tasks['body_orientation'].rotation_desired
        assert np.arctan2(desired[1, 0], desired[0, 0]) == pytest.approx(twist, abs=1e-9)


def test_quaternion_state_rotation_consistent(model):
    rot = pin.rpy.rpyToMatrix(0.0, 0.1, 0.3)
    assert np.allclose(pin.Quaternion(rot).toRotationMatrix(), rot)


def test_torque_rows_use_the_measured_bus_and_shrink_about_the_centre(model):
    from humanoid_actuators import load_default_model
    actuators = load_default_model()
    controller = WbicController(model, load_config_file(os.path.join(ROOT, 'config',
                                                                     'wbic.yaml')), actuators)
    cfg = controller.config
    state = stand_state(model)
    speed = np.full(16, 15.0)       # fast enough for the back-EMF to bind on every joint
    controller.dyn.update(np.r_[state.base_position, state.base_quat, state.joint_position],
                          np.r_[np.zeros(6), speed])
    gains = cfg.phases['takeoff']
    # No reading yet: the configured (planner's) bus voltage.
    limits = controller.torque_limits(gains, now=1.0)
    low, high = actuators.torque_limits(speed, cfg.torque_limit_bus_voltage)
    centre, half = 0.5 * (high + low), 0.5 * (high - low)
    assert np.allclose(limits.upper, centre + cfg.torque_limit_share * half)
    assert np.allclose(limits.lower, centre - cfg.torque_limit_share * half)
    assert np.all(limits.lower >= low) and np.all(limits.upper <= high)
    assert np.array_equal(limits.kp, gains.joint_kp)
    # A fresh reading of a full battery widens the interval at speed; a stale one is ignored.
    controller.set_bus_voltage(60.0, stamp=0.995)
    fresh = controller.torque_limits(gains, now=1.0)
    assert np.all(fresh.upper - fresh.lower >= limits.upper - limits.lower - 1e-9)
    assert np.any(fresh.upper - fresh.lower > limits.upper - limits.lower + 1.0)
    stale = controller.torque_limits(gains, now=1.0 + 2 * cfg.stale_state_s)
    assert np.allclose(stale.upper, limits.upper)
    controller.set_bus_voltage(float('nan'), stamp=1.1)     # ignored, not stored
    assert np.allclose(controller.torque_limits(gains, now=1.0).upper, fresh.upper)
    # Off: share 0, or no actuator model.
    controller.configure(dataclasses.replace(cfg, torque_limit_share=0.0))
    assert controller.torque_limits(gains, now=1.0) is None
    assert WbicController(model, cfg).torque_limits(gains, now=1.0) is None


def turning_plan(controller, state, rate=15.0):
    """A plan that stands 0.4 s, then turns about +y at rate (rad/s) for a 0.3 s flight."""
    times = np.linspace(0.0, 0.7, 15)
    k = len(times)
    flight = times > 0.4 + 1e-9
    omega = np.zeros((k, 3))
    omega[flight, 1] = rate
    angle = np.concatenate([[0.0], np.cumsum(np.diff(times) * omega[1:, 1])])
    quat = np.array([[0.0, np.sin(a / 2), 0.0, np.cos(a / 2)] for a in angle])
    plan = static_plan(controller, state)
    joints = np.linspace(pose_joint_positions('crouch'), pose_joint_positions('stand'), k)
    contact = np.tile(~flight[:, None], (1, 4))
    force = np.zeros((k, 4, 3))
    force[~flight, :, 2] = controller.dyn.mass * 9.81 / 4
    return dataclasses.replace(
        plan, motion='frontflip', times=times, base_quat=quat, base_angular_velocity=omega,
        joint_position=joints, joint_velocity=np.zeros((k, 16)),
        com_position=np.tile(plan.com_position[0], (k, 1)), com_velocity=np.zeros((k, 3)),
        com_acceleration=np.zeros((k, 3)), angular_momentum=np.zeros((k, 3)),
        contact_position=np.tile(plan.contact_position[0], (k, 1, 1)), contact_force=force,
        in_contact=contact, liftoff_time=0.4, touchdown_time=0.7,
        flight_corrections=(TURN_SYNC,))


def test_flight_follows_the_plan_by_its_turn_within_a_window(controller, model):
    from humanoid_wbic.references import flight_turn
    state = stand_state(model)
    plan = turning_plan(controller, state)
    turn = flight_turn(plan)
    assert np.allclose(turn.axis, [0.0, 1.0, 0.0]) and turn.total == pytest.approx(4.5)
    assert turn.time_at(1.5) == pytest.approx(0.5)
    assert flight_turn(static_plan(controller, state)) is None       # no turn at all
    controller.set_plan(plan)

    def plan_times(rate, window, steps=50, dt=0.002):
        controller.configure(dataclasses.replace(controller.config,
                                                 flight_turn_sync_window_s=window))
        controller.set_phase(pm.STAND, 0.0)
        controller.set_phase(pm.FLIGHT, 1.0, 'frontflip')
        turning = dataclasses.replace(state, base_angular_velocity=np.array([0.0, rate, 0.0]))
        return [controller.flight_plan_time(turning, 1.0 + i * dt) for i in range(steps + 1)]

    clock = 0.4 + 0.1
    assert plan_times(16.5, 0.0)[-1] == pytest.approx(clock)          # off: by the clock
    assert plan_times(15.0, 0.05)[-1] == pytest.approx(clock, abs=1e-9)  # on plan: the same
    # 10 % fast: 1.65 rad turned in 0.1 s is the plan's turn at 0.51 s; 70 % fast: clipped to
    # the window; slow: behind the clock, and never back in time when the body stops turning.
    assert plan_times(16.5, 0.05)[-1] == pytest.approx(0.51)
    assert plan_times(25.5, 0.05)[-1] == pytest.approx(clock + 0.05)
    slow = plan_times(13.5, 0.05)
    assert slow[-1] == pytest.approx(0.49) and np.all(np.diff(slow) >= 0.0)
    assert np.all(np.diff(plan_times(0.0, 0.05)) >= 0.0)
    # A plan without turn_sync (the jumps, a small turn) is followed by the clock whatever the
    # body does.
    controller.set_plan(dataclasses.replace(turning_plan(controller, state, rate=3.0),
                                            flight_corrections=()))
    assert plan_times(4.0, 0.05)[-1] == pytest.approx(clock)


@pytest.mark.parametrize('corrections, synced', [((TURN_SYNC,), True), ((), False)])
def test_flight_follows_the_turn_only_for_a_plan_with_turn_sync(controller, model, corrections,
                                                                synced):
    """turn_sync is the plan's: the same large turn, with it the body's angle sets the plan
    time, without it the clock does, whatever the config."""
    state = stand_state(model)
    controller.set_plan(dataclasses.replace(turning_plan(controller, state),
                                            flight_corrections=corrections))
    controller.configure(dataclasses.replace(controller.config, flight_turn_sync_window_s=0.05))
    controller.set_phase(pm.STAND, 0.0)
    controller.set_phase(pm.FLIGHT, 1.0, 'frontflip')
    fast = dataclasses.replace(state, base_angular_velocity=np.array([0.0, 16.5, 0.0]))
    times = [controller.flight_plan_time(fast, 1.0 + i * 0.002) for i in range(51)]
    assert times[-1] == pytest.approx(0.51 if synced else 0.5)


def test_flight_joint_rates_are_the_derivative_of_the_followed_plan(controller, model):
    """In a followed turn the joint rates sent are the plan's times d(plan time)/dt."""
    state = stand_state(model)
    plan = turning_plan(controller, state)
    rates = np.tile(np.linspace(-2.0, 2.0, 16), (len(plan.times), 1))
    controller.set_plan(dataclasses.replace(plan, joint_velocity=rates))
    controller.configure(dataclasses.replace(controller.config, flight_turn_sync_window_s=0.05))

    def rates_sent(*body_rates, dt=0.002):
        """qd_des after following the body rates (rad/s about +y), one per 2 ms tick."""
        controller.set_phase(pm.STAND, 0.0)
        controller.set_phase(pm.FLIGHT, 1.0, 'frontflip')
        for i, body_rate in enumerate(body_rates):
            turning = dataclasses.replace(state, stamp=1.0 + i * dt,
                                          base_angular_velocity=np.array([0.0, body_rate, 0.0]))
            command = controller.compute(turning, 1.0 + i * dt)
        return command.qd_des

    planned = rates[0]
    assert np.allclose(rates_sent(*[15.0] * 25), planned)         # on plan: the plan's rates
    assert np.allclose(rates_sent(*[16.5] * 25), 1.1 * planned)   # 10 % fast: 10 % faster
    # 70 % fast: clipped to the window's edge after 71 ms, which moves with the clock.
    assert np.allclose(rates_sent(*[25.5] * 50), planned)
    # The body stops turning inside the window: the plan time stands, and so do the joints.
    assert np.allclose(rates_sent(*([16.5] * 25 + [0.0] * 3)), 0.0)


def test_flight_feedforward_gives_the_plans_joint_accelerations_in_free_flight(controller,
                                                                               model):
    state = stand_state(model)
    plan = static_plan(controller, state)
    k = len(plan.times)
    ramp = np.linspace(0.0, 1.0, k)[:, None] * np.linspace(-2.0, 2.0, 16)[None, :]
    plan = dataclasses.replace(plan, joint_velocity=ramp)
    controller.set_plan(plan)
    controller.set_phase(pm.FLIGHT, 1.0, 'forward_jump')
    spinning = dataclasses.replace(state, base_angular_velocity=np.array([0.0, 5.0, 0.0]),
                                   joint_velocity=np.full(16, 0.5))
    command = controller.compute(spinning, 1.0)
    wanted = plan.sample(plan.liftoff_time).joint_acceleration
    assert np.abs(wanted).max() > 4.0
    # The free-floating forward dynamics (base unactuated) under tau_ff alone.
    data = model.createData()
    q, v = state_from_world_twist(spinning.base_position, spinning.base_quat,
                                  spinning.base_linear_velocity, spinning.base_angular_velocity,
                                  spinning.joint_position, spinning.joint_velocity)
    acceleration = pin.aba(model, data, q, v, np.concatenate([np.zeros(6), command.tau_ff]))
    assert np.allclose(acceleration[6:], wanted, atol=1e-6)
    # The share scales it; 0 is the paper's joint PD alone.
    controller.configure(dataclasses.replace(controller.config, flight_feedforward_share=0.0))
    assert np.all(controller.compute(spinning, 1.0).tau_ff == 0.0)
