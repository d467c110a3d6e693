"""LandingController (humanoid_mpc.landing_controller): the MPC node's logic without ROS.

States are RobotState messages of the MuJoCo simulator standing still (humanoid_sim.sim_node's
robot_state_message), stamped as the sim would stamp them.
"""
import copy
import dataclasses
import math
import os

import numpy as np
import pinocchio as pin
import pytest

from humanoid_actuators import load_default_battery, load_default_model
from humanoid_description.joints import JOINT_NAMES
from humanoid_description.model import load_pinocchio_model
from humanoid_mpc import landing_controller
from humanoid_mpc.config import load_mpc_config
from humanoid_mpc.landing_controller import LandingController
from humanoid_sim.sim_node import robot_state_message, stamp_of
from humanoid_sim.simulator import HumanoidSimulator

ROOT = os.path.abspath(os.path.join(os.path.dirname(__file__), '..', '..'))
TICK_S = 0.002      # the sim's control tick (500 Hz)


def assert_on_period(solved, period):
    """Solves at the first tick at or after each boundary: one period apart to within a tick
    each, and no drift (the n-th comes n periods after the first, to within a tick)."""
    gaps = np.diff(solved)
    assert np.all(np.abs(gaps - period) < TICK_S + 1e-9), gaps
    assert np.all(np.abs(np.asarray(solved) - solved[0] - period * np.arange(len(solved)))
                  < TICK_S + 1e-9), solved


@pytest.fixture(scope='module')
def standing_state():
    actuators = load_default_model()
    sim = HumanoidSimulator(actuators, load_default_battery())
    sim.reset('stand')
    state = robot_state_message(sim)
    state.foot_contact = [True] * 4     # the reset pose is 2 mm above the floor
    return state


@pytest.fixture
def controller():
    config = load_mpc_config(os.path.join(ROOT, 'config', 'mpc.yaml'))
    model = load_pinocchio_model(armature=load_default_model().reflected_inertia)
    return LandingController(config, model)


def at(state, seconds, tick):
    state = copy.deepcopy(state)
    state.header.stamp = stamp_of(seconds)
    state.control_tick = tick
    return state


def test_latches_on_the_first_state_and_solves_at_rate_hz_of_sim_time(controller,
                                                                        standing_state):
    # The second solve comes impact_resolve_s after the touchdown's, then one every period.
    impact = controller.config.impact_resolve_s
    assert 0.0 < impact < 1.0 / controller.config.rate_hz
    controller.config = dataclasses.replace(controller.config, impact_resolve_s=0.0)
    period = 1.0 / controller.config.rate_hz
    solved = []
    window = 0.35
    for tick in range(int(window / TICK_S)):
        step = controller.on_state(at(standing_state, 1.0 + TICK_S * tick, tick))
        if tick == 0:
            assert step.started.startswith('landing: touchdown CoM height')
        else:
            assert not step.started
        if step.solution is not None:
            assert step.solution.success, step.solution.status
            assert step.mask.all()          # full-contact landing
            solved.append(1.0 + TICK_S * tick)
    assert solved[0] == 1.0
    assert_on_period(solved, period)
    assert len(solved) == math.floor((window - TICK_S) / period) + 1   # 1.0 + k / rate_hz
    assert controller.reference.height == pytest.approx(
        controller.estimator.estimate(standing_state)[0][5] + controller.config.height_offset)


def test_the_second_solve_follows_the_impact(controller, standing_state):
    period = 1.0 / controller.config.rate_hz
    impact = controller.config.impact_resolve_s
    solved = []
    for tick in range(int(0.35 / TICK_S)):
        step = controller.on_state(at(standing_state, 1.0 + TICK_S * tick, tick))
        if step.solution is not None:
            assert step.solution.success, step.solution.status
            solved.append(TICK_S * tick)
    assert solved[0] == 0.0
    assert impact <= solved[1] < impact + TICK_S
    assert_on_period(solved[1:], period)
    # One period or more: no extra solve (the configured value is then the period).
    for value in (period, 2 * period):
        controller.restart()
        controller.config = dataclasses.replace(controller.config, impact_resolve_s=value)
        times = [TICK_S * tick for tick in range(int(0.25 / TICK_S))
                 if controller.on_state(at(standing_state, 2.0 + TICK_S * tick, tick)).solution]
        assert times[0] == 0.0 and len(times) >= 3
        assert_on_period(times, period)


def test_the_landing_mpc_is_built_before_the_touchdown(controller, standing_state,
                                                     monkeypatch):
    # Building an MPC costs 2-3 solves: the touchdown's solve must find one ready, with the
    # touchdown posture's inertia set on it; a restart (take-off, flight) builds the next.
    built = []

    class CountedMpc(landing_controller.LandingMpc):
        def __init__(self, config):
            super().__init__(config)
            built.append(self)

    monkeypatch.setattr(landing_controller, 'LandingMpc', CountedMpc)
    fresh = LandingController(controller.config, controller.estimator.model)
    assert len(built) == 1
    fresh.restart()                                   # an unused one is kept
    assert len(built) == 1
    step = fresh.on_state(at(standing_state, 1.0, 0))
    assert step.solution is not None and step.solution.success
    assert len(built) == 1 and fresh.mpc is built[0]
    inertia = fresh.estimator.body_inertia(standing_state)
    assert np.allclose(fresh.mpc.model.body_inertia, inertia, atol=1e-12)
    assert fresh.mpc.config.mass == pytest.approx(fresh.estimator.mass)
    fresh.restart()                                   # the used one is not reused
    assert len(built) == 2 and fresh.mpc is built[0]
    # A parameter change takes effect at the next touchdown: its MPC has the new config.
    fresh.config = dataclasses.replace(fresh.config, r_weight=2.0 * fresh.config.r_weight)
    fresh.on_state(at(standing_state, 2.0, 0))
    assert len(built) == 3 and fresh.mpc is built[2]
    assert fresh.mpc.config.r_weight == fresh.config.r_weight


def test_plan_yaw_and_tilt_enter_the_set_point(controller, standing_state):
    class Quaternion:
        x, y, z, w = 0.0, 0.0, math.sin(math.pi / 2), math.cos(math.pi / 2)   # yaw pi
    controller.set_landing_orientation(Quaternion())
    controller.on_state(at(standing_state, 2.0, 0))
    # The plan's yaw, at the turn nearest the touchdown yaw (0): +-pi.
    assert abs(controller.reference.orientation[2]) == pytest.approx(math.pi, abs=1e-9)
    assert controller.reference.orientation[:2] == pytest.approx([0.0, 0.0], abs=1e-9)


def test_no_contact_waits_and_bad_states_are_refused(controller, standing_state):
    state = at(standing_state, 3.0, 0)
    state.foot_contact = [False] * 4
    step = controller.on_state(state)
    assert step.solution is None and 'no foot in contact' in step.note
    assert controller.reference is None
    state.foot_contact = [True] * 4
    state.joint_position = [math.nan] + list(state.joint_position[1:])
    step = controller.on_state(state)
    assert step.solution is None and 'NaN' in step.note
    state.joint_position = list(state.joint_position[:-1])
    step = controller.on_state(state)
    assert step.solution is None and 'joint positions' in step.note


def test_lumped_angular_velocity_is_the_average_one_not_the_torsos(controller, standing_state):
    # The lumped body's I omega must be the robot's centroidal momentum. Turned as one rigid
    # body (joints still) the average rate is the torso's; with the torso still and both legs
    # swinging the same way it is not zero, and it turns about the hips' axis with them.
    rigid = copy.deepcopy(standing_state)
    rigid.base_twist.angular.y = 2.0
    x = controller.estimator.estimate(rigid)[0]
    np.testing.assert_allclose(x[6:9], [0.0, 2.0, 0.0], atol=1e-9)

    estimator = controller.estimator
    model, data = estimator.model, estimator.data
    legs = copy.deepcopy(standing_state)
    speeds = np.zeros(len(JOINT_NAMES))
    hips = [JOINT_NAMES.index(f'{side}_hip_pitch') for side in ('left', 'right')]
    speeds[hips] = 5.0
    legs.joint_velocity = speeds.tolist()
    x = estimator.estimate(legs)[0]
    q = estimator.configuration(legs)[0]
    joint = model.getJointId('left_hip_pitch')
    pin.computeJointJacobians(model, data, q)
    axis = pin.getJointJacobian(model, data, joint, pin.LOCAL_WORLD_ALIGNED)[
        3:, model.joints[joint].idx_v]
    assert abs(axis[1]) > 0.99                      # standing: the hip pitch is about y
    assert abs(x[7]) > 0.05 and np.sign(x[7]) == np.sign(axis[1])
    assert abs(x[6]) < 0.01 * abs(x[7]) and abs(x[8]) < 0.01 * abs(x[7])
