"""The flight's touchdown timing (ROS-free): the impact's predicted capture point, the advance."""
import dataclasses
import math
import os

import numpy as np
import pinocchio as pin
import pytest

from humanoid_description.model import load_pinocchio_model
from humanoid_description.poses import base_height_on_surface, pose_joint_positions
from humanoid_description import phases as pm
from humanoid_wbic.config import load_config_file
from humanoid_wbic.controller import StateData, WbicController
from humanoid_wbic.references import LANDING_HIP_OFFSET, TOUCHDOWN_TIMING, PlanData, flight_turn
from humanoid_wbic.robot_dynamics import RobotDynamics
from humanoid_wbic.touchdown_timing import (HipOffsetSettings, LandingHipOffset, TimingSettings,
                                            TouchdownTiming, flight_geometry, hip_offset_sign,
                                            impact_capture_point, predict_touchdown)

ROOT = os.path.abspath(os.path.join(os.path.dirname(__file__), '..', '..'))
G = 9.81
MASS = 21.0
LIFTOFF, TOUCHDOWN = 0.4, 0.85
RATE = -12.0        # rad/s about y: a back flip's turn
MOMENTUM = -9.5     # kg m^2/s about y
FEET = np.array([-0.14, 0.0, -0.63])   # mean contact point minus the CoM (world), held


@pytest.fixture(scope='module')
def model():
    return load_pinocchio_model(armature=np.full(16, 0.01))


def ballistic_plan(flight_corrections=(TOUCHDOWN_TIMING, LANDING_HIP_OFFSET)):
    """A flight from (0, 0, 0.63) at 2.2 m/s up, 0.1 m/s back, turning at RATE about y with
    MOMENTUM, the feet at FEET from the CoM at the knots (between them the contacts are
    linear and the CoM ballistic: up to g dt^2 / 8 = 0.8 mm apart), knots every 25 ms;
    carrying flight_corrections."""
    times = np.arange(0.0, TOUCHDOWN + 1e-9, 0.025)
    k = len(times)
    flying = times > LIFTOFF + 1e-9
    tau = np.clip(times - LIFTOFF, 0.0, None)
    v0 = np.array([-0.1, 0.0, 2.2])
    com = np.array([0.0, 0.0, 0.63]) + np.outer(tau, v0)
    com[:, 2] -= 0.5 * G * tau ** 2
    velocity = np.tile(v0, (k, 1))
    velocity[:, 2] -= G * tau
    acceleration = np.zeros((k, 3))
    acceleration[flying, 2] = -G
    omega = np.zeros((k, 3))
    omega[flying, 1] = RATE
    angle = RATE * tau
    quat = np.array([[0.0, math.sin(a / 2), 0.0, math.cos(a / 2)] for a in angle])
    momentum = np.zeros((k, 3))
    momentum[flying, 1] = MOMENTUM
    contacts = np.repeat((com + FEET)[:, None, :], 4, axis=1)
    contacts[~flying, :, 2] = 0.0
    ground = float(com[-1, 2] + FEET[2])
    contacts[-1, :, 2] = ground
    force = np.zeros((k, 4, 3))
    joints = np.tile(pose_joint_positions('stand'), (k, 1))
    return PlanData('backflip', times, quat, omega, joints, np.zeros((k, 16)), com, velocity,
                    acceleration, momentum, contacts, force, np.tile(~flying[:, None], (1, 4)),
                    LIFTOFF, TOUCHDOWN, joints[0], joints[0], quat[-1],
                    flight_corrections=flight_corrections), ground


def settings(**changes):
    base = TimingSettings(decision_time_s=0.1, window_s=0.04,
                          target_m=-0.075, gain_s_per_m=0.6, max_advance_s=0.05,
                          advance_rate=0.4, body_turn_share=0.5)
    return dataclasses.replace(base, **changes)


def test_free_flight_momentum_is_pinocchios_centroidal_momentum(model):
    dyn = RobotDynamics(model)
    rng = np.random.default_rng(4)
    q = pin.randomConfiguration(model, -np.ones(model.nq), np.ones(model.nq))
    v = rng.normal(size=model.nv)
    com, com_velocity, momentum = dyn.free_flight_momentum(q, v)
    data = model.createData()
    pin.ccrba(model, data, q, v)
    assert np.allclose(momentum, data.hg.angular, atol=1e-10)
    assert np.allclose(com, pin.centerOfMass(model, data, q, v), atol=1e-12)
    assert np.allclose(com_velocity, data.vcom[0], atol=1e-12)


def test_impact_capture_point_by_hand_and_as_the_run_report_measures_it():
    # The WBIC's prediction and the report's measure share humanoid_description.centroidal.
    # Feet 0.1 m behind and 0.6 m under the CoM, falling at 2 m/s, turning back at -5.
    feet = np.array([-0.1, 0.0, -0.6])
    velocity = np.array([0.0, 0.0, -2.0])
    momentum = np.array([0.0, -5.0, 0.0])
    about_feet_y = -5.0 + MASS * (0.1 * -2.0) * -1.0      # L_G + ((r_G - r_c) x m v)_y
    expected_x = 0.1 + about_feet_y / (MASS * 0.6) * math.sqrt(0.6 / G)
    xi = impact_capture_point(feet, velocity, momentum, MASS, G)
    assert xi == pytest.approx([expected_x, 0.0])
    from humanoid_recording.report.physics import impact_capture_point as measured
    about_feet = momentum + np.cross(-feet, MASS * velocity)
    assert np.allclose(measured(about_feet, feet, MASS, G), xi)
    with pytest.raises(ValueError, match='not below the CoM'):
        impact_capture_point(np.array([0.0, 0.0, 0.1]), velocity, momentum, MASS, G)


def test_prediction_of_a_flight_that_follows_its_plan():
    plan, ground = ballistic_plan()
    geometry = flight_geometry(plan, flight_turn(plan))
    assert geometry.ground_height == pytest.approx(ground)
    assert geometry.turn_momentum == pytest.approx(-MOMENTUM)     # about the turn's axis, -y
    for now in (0.45, 0.6, 0.75):
        sample = plan.sample(now)
        quat = pin.Quaternion(sample.rotation).coeffs()            # xyzw
        for share in (0.0, 0.5, 1.0):
            prediction = predict_touchdown(geometry, now, sample.com_position,
                                           sample.com_velocity, sample.angular_momentum,
                                           quat, MASS, G, share)
            assert prediction.time_to_touchdown == pytest.approx(TOUCHDOWN - now, abs=0.002)
            assert np.allclose(prediction.feet_offset, FEET, atol=2e-3)
            expected = impact_capture_point(FEET, plan.com_velocity[-1], plan.angular_momentum[-1],
                                            MASS, G)
            assert np.allclose(prediction.capture_point, expected, atol=0.01)
    # Along the turn (-y x up = -x): the capture point's -x.
    assert prediction.along_turn(geometry.turn_axis) == pytest.approx(-prediction.capture_point[0])


def test_prediction_turns_the_feet_with_the_bodys_lead_and_momentum():
    plan, _ = ballistic_plan()
    geometry = flight_geometry(plan, flight_turn(plan))
    now = 0.6
    sample = plan.sample(now)
    lead = 0.1      # rad further along the turn (-y) than the plan
    ahead = pin.exp3(np.array([0.0, -lead, 0.0])) @ sample.rotation
    quat = pin.Quaternion(ahead).coeffs()
    args = (sample.com_position, sample.com_velocity, sample.angular_momentum, quat, MASS, G)
    world = predict_touchdown(geometry, now, *args[:3], args[3], MASS, G, 0.0)
    body = predict_touchdown(geometry, now, *args[:3], args[3], MASS, G, 1.0)
    half = predict_touchdown(geometry, now, *args[:3], args[3], MASS, G, 0.5)
    assert np.allclose(world.feet_offset, FEET, atol=2e-3)        # share 0: the plan's world
    turned = pin.exp3(np.array([0.0, -lead, 0.0])) @ FEET
    assert np.allclose(body.feet_offset, turned, atol=2e-3)       # share 1: turned with it
    assert np.allclose(half.feet_offset, 0.5 * (FEET + turned), atol=2e-3)
    # 10 % more momentum: the plan's remaining turn (RATE x time left) grows by 10 %.
    more = predict_touchdown(geometry, now, sample.com_position, sample.com_velocity,
                             1.1 * sample.angular_momentum, pin.Quaternion(sample.rotation)
                             .coeffs(), MASS, G, 1.0)
    extra = 0.1 * abs(RATE) * more.time_to_touchdown
    assert np.allclose(more.feet_offset, pin.exp3(np.array([0.0, -extra, 0.0])) @ FEET,
                       atol=2e-3)
    with pytest.raises(ValueError, match='com'):
        predict_touchdown(geometry, now, [0.0, np.nan, 0.6], *args[1:], 0.5)
    with pytest.raises(ValueError, match='body_turn_share'):
        predict_touchdown(geometry, now, *args, 1.5)


def test_no_prediction_when_the_feet_never_come_down():
    plan, _ = ballistic_plan()
    geometry = flight_geometry(plan, flight_turn(plan))
    sample = plan.sample(0.5)
    rising = sample.com_velocity + np.array([0.0, 0.0, 50.0])
    quat = pin.Quaternion(sample.rotation).coeffs()
    assert predict_touchdown(geometry, 0.5, sample.com_position, rising,
                             sample.angular_momentum, quat, MASS, G, 0.5) is None


def run_timing(timing, predictions, dt=0.002, steps=150):
    """Advance and rate per tick, a prediction each tick while the window is open."""
    out = []
    for i in range(steps + 1):
        t = i * dt
        along = predictions if timing.wants_prediction(t) else None
        out.append(timing.update(t, t, along))
    return np.array(out)


def test_timing_advances_once_past_the_target_and_delays_only_within_max_delay():
    cfg = settings()
    ticks = run_timing(TouchdownTiming(cfg), -0.025)      # 0.05 m past the target
    before = ticks[:50]                                     # t < 0.1 s: not decided
    assert np.all(before == 0.0)
    assert ticks[-1, 0] == pytest.approx(0.6 * 0.05)        # gain x error
    ramp = ticks[51:, 1]
    assert np.all(ramp <= cfg.advance_rate + 1e-9) and ramp.max() == pytest.approx(0.4)
    # Short of the target: no advance, and with max_delay_s 0 no delay; far past it: clipped.
    assert cfg.max_delay_s == 0.0
    assert np.all(run_timing(TouchdownTiming(cfg), -0.2)[:, 0] == 0.0)
    assert run_timing(TouchdownTiming(cfg), 1.0)[-1, 0] == pytest.approx(cfg.max_advance_s)
    # With a max_delay_s: short of the target by 0.05 m, delayed by gain x error; far short,
    # clipped; ramped at advance_rate as the advance is.
    delaying = settings(max_delay_s=0.03)
    ticks = run_timing(TouchdownTiming(delaying), -0.125)
    assert ticks[-1, 0] == pytest.approx(-0.6 * 0.05)
    assert ticks[51:, 1].min() == pytest.approx(-delaying.advance_rate)
    assert run_timing(TouchdownTiming(delaying), -1.0)[-1, 0] == pytest.approx(-0.03)
    # Decided once: the mean over the window, not the later predictions.
    timing = TouchdownTiming(cfg)
    run_timing(timing, -0.025)
    assert timing.decided[0] == pytest.approx(-0.025) and not timing.wants_prediction(0.2)
    assert 20 <= len(timing.window.predictions) <= 21              # 0.06..0.1 s at 2 ms


def stand_state(model):
    qj = pose_joint_positions('stand')
    return StateData(1.0, np.array([0.0, 0.0, base_height_on_surface(model, qj)]),
                     np.array([0.0, 0.0, 0.0, 1.0]), np.array([-0.1, 0.0, 1.5]), np.zeros(3),
                     qj.copy(), np.zeros(16), (False,) * 4)


@pytest.mark.parametrize('corrections, advanced', [((TOUCHDOWN_TIMING,), True), ((), False)])
def test_flight_plan_time_runs_ahead_for_the_timed_motions_only(model, corrections, advanced):
    controller = WbicController(model, load_config_file(os.path.join(ROOT, 'config',
                                                                     'wbic.yaml')))
    # Any predicted capture point is past a target this far back: the largest advance.
    timing = dataclasses.replace(controller.config.touchdown_timing, target_m=-10.0)
    controller.configure(dataclasses.replace(controller.config, touchdown_timing=timing,
                                             flight_turn_sync_window_s=0.0))
    plan, _ = ballistic_plan(corrections)
    controller.set_plan(plan)
    controller.set_phase(pm.STAND, 0.0)
    controller.set_phase(pm.FLIGHT, 1.0, plan.motion)
    state = stand_state(model)
    dt = 0.002
    times, rates = [], []
    for i in range(151):
        now = 1.0 + i * dt
        times.append(controller.flight_plan_time(dataclasses.replace(state, stamp=now), now))
        rates.append(controller._flight_time_rate)
    clock = LIFTOFF + np.arange(151) * dt
    advance = np.array(times) - clock
    if not advanced:
        assert np.allclose(advance, 0.0) and np.allclose(rates, 1.0)
        return
    assert np.allclose(advance[:50], 0.0)                   # before the decision at 0.1 s
    assert advance[50] <= timing.advance_rate * dt + 1e-12
    assert advance[-1] == pytest.approx(timing.max_advance_s)
    assert max(rates) == pytest.approx(1.0 + timing.advance_rate)
    assert np.all(np.diff(advance) >= -1e-12)


def hip_settings(**changes):
    base = HipOffsetSettings(decision_time_s=0.1, window_s=0.04,
                             target_m=-0.045, gain_rad_per_m=1.5, max_offset_rad=0.15,
                             offset_rate=0.6)
    return dataclasses.replace(base, **changes)


def test_hip_offset_is_decided_once_from_the_window_and_ramped_in():
    cfg = hip_settings()
    # 0.05 m short of the target along the turn, a positive pitch moving the feet along it:
    # the feet are swung back against the turn by a negative pitch, gain x error.
    ticks = run_timing(LandingHipOffset(cfg, +1), -0.095)
    assert np.all(ticks[:50] == 0.0)                        # before the decision at 0.1 s
    assert ticks[-1, 0] == pytest.approx(-1.5 * 0.05)
    assert np.all(np.abs(ticks[51:, 1]) <= cfg.offset_rate + 1e-9)
    assert ticks[51:, 1].min() == pytest.approx(-cfg.offset_rate)
    # The other sign of the hips' lever, a prediction past the target, a far one: clipped.
    assert run_timing(LandingHipOffset(cfg, -1), -0.095)[-1, 0] == pytest.approx(0.075)
    assert run_timing(LandingHipOffset(cfg, +1), 0.005)[-1, 0] == pytest.approx(0.075)
    # (0.15 rad at 0.6 rad/s: 0.25 s after the decision.)
    assert run_timing(LandingHipOffset(cfg, +1), -1.0, steps=250)[-1, 0] == pytest.approx(-0.15)
    assert np.all(run_timing(LandingHipOffset(cfg, 0), -1.0)[:, 0] == 0.0)
    # Decided once, from the window's mean: no prediction wanted after it.
    offset = LandingHipOffset(cfg, +1)
    run_timing(offset, -0.095)
    assert offset.window.mean == pytest.approx(-0.095) and not offset.wants_prediction(0.2)


def test_hip_offset_sign_follows_the_turn_and_the_hips_lever():
    plan, _ = ballistic_plan()
    geometry = flight_geometry(plan, flight_turn(plan))
    upright = np.tile(np.eye(3), (len(geometry.times), 1, 1))
    back = dataclasses.replace(geometry, rotations=upright, turn_axis=np.array([0., -1., 0.]))
    front = dataclasses.replace(back, turn_axis=np.array([0.0, 1.0, 0.0]))
    spin = dataclasses.replace(back, turn_axis=np.array([0.0, 0.0, 1.0]))
    # A back flip turns about -y: along the turn is -x, where a positive hip pitch swings the
    # feet; a front flip's turn is +x; a spin has no horizontal direction.
    assert hip_offset_sign(back) == 1
    assert hip_offset_sign(front) == -1
    assert hip_offset_sign(spin) == 0
    # Facing sideways to a pitch turn the hips' pitch does not act along it.
    sideways = dataclasses.replace(back, rotations=np.tile(
        pin.rpy.rpyToMatrix(0.0, 0.0, math.pi / 2), (len(geometry.times), 1, 1)))
    assert hip_offset_sign(sideways) == 0


@pytest.mark.parametrize('corrections, offset', [((LANDING_HIP_OFFSET,), True), ((), False)])
def test_flight_hip_pitch_targets_carry_the_offset_for_its_motions_only(model, corrections,
                                                                        offset):
    config = load_config_file(os.path.join(ROOT, 'config', 'wbic.yaml'))
    # A target far along the turn: every prediction is short of it, the largest offset.
    hips = hip_settings(target_m=10.0)
    config = dataclasses.replace(config, landing_hip_offset=hips, flight_turn_sync_window_s=0.0)
    targets = {}
    for case, carried in (('with', corrections), ('without', ())):
        controller = WbicController(model, config)
        plan, _ = ballistic_plan(carried)
        controller.set_plan(plan)
        controller.set_phase(pm.STAND, 0.0)
        controller.set_phase(pm.FLIGHT, 1.0, plan.motion)
        state = stand_state(model)
        commands = [controller.compute(dataclasses.replace(state, stamp=1.0 + i * 0.002),
                                       1.0 + i * 0.002) for i in range(251)]
        targets[case] = np.array([c.q_des for c in commands])
    hip_pitch = [2, 10]
    delta = targets['with'] - targets['without']
    others = [j for j in range(16) if j not in hip_pitch]
    assert np.allclose(delta[:, others], 0.0)
    if not offset:
        assert np.allclose(delta, 0.0)
        return
    assert np.allclose(delta[:50], 0.0)                       # before the decision
    # The ballistic plan turns about -y (sign +1 at its touchdown attitude): feet swung back.
    assert np.allclose(delta[-1, hip_pitch], -hips.max_offset_rad)
