"""Closed loop without ROS: the WBIC controller (config/wbic.yaml) on the MuJoCo simulator
(humanoid_sim.simulator, actuator/battery model on) in STAND: balance, a 5 N s sideways push
at the torso, a 4 cm crouch and rise at 0.05 m/s with a CoM error bound. ~5 s of sim time."""
import os

import numpy as np
import pytest
import yaml

from humanoid_description.model import load_pinocchio_model
from humanoid_wbic.config import controller_config, flatten_ros_parameters
from humanoid_wbic.controller import MODE_TRACK, StateData, WbicController

ROOT = os.path.abspath(os.path.join(os.path.dirname(__file__), '..', '..'))
DT = 0.002
COM_ERROR_BOUND = 0.01    # m, |CoM z - rate-limited reference| during the crouch and the rise


def test_stand_push_and_crouch_in_the_simulator():
    actuators = pytest.importorskip('humanoid_actuators')
    simulator = pytest.importorskip('humanoid_sim.simulator')
    model_act = actuators.load_default_model()
    sim = simulator.HumanoidSimulator(model_act, actuators.load_default_battery())
    model = load_pinocchio_model(armature=model_act.reflected_inertia)
    with open(os.path.join(ROOT, 'config', 'wbic.yaml')) as stream:
        params = flatten_ros_parameters(yaml.safe_load(stream))
    controller = WbicController(model, controller_config(params))
    events = {int(1.0 / DT): ('push', None), int(2.5 / DT): ('height', -0.04),
              int(4.0 / DT): ('height', 0.0)}
    log = []
    for k in range(int(5.5 / DT)):
        if k in events:
            kind, value = events[k]
            if kind == 'push':
                sim.apply_push('base', [0.0, 5.0, 0.0], 0.01)
            else:
                controller.configure(controller_config({**params, 'stand.com_height': value}))
        qw = sim.base_quaternion_wxyz
        state = StateData(sim.time, sim.base_position.copy(), np.r_[qw[1:], qw[0]],
                          sim.base_linear_velocity_world.copy(),
                          sim.base_angular_velocity_world.copy(), sim.joint_positions.copy(),
                          sim.joint_velocities.copy(), tuple(sim.foot_contacts))
        command = controller.compute(state, sim.time)
        assert command.mode == MODE_TRACK, command.reason
        sim.set_command(simulator.JointCommandArrays(command.q_des, command.qd_des,
                                                     command.tau_ff, command.kp, command.kd))
        sim.step_tick()
        log.append((sim.time, *sim.com_position,
                    controller.tasks['com_position'].position_desired[2],
                    all(sim.foot_contacts)))
    log = np.array(log)
    t, com, ref, contact = log[:, 0], log[:, 1:4], log[:, 4], log[:, 5]
    quiet = t < 1.0
    assert np.ptp(com[quiet, 0]) < 0.005 and np.ptp(com[quiet, 1]) < 0.005
    after_push = (t > 1.0) & (t < 2.5)
    assert np.abs(com[after_push, 1]).max() < 0.06
    assert contact[(t > 2.0) & (t < 2.5)].all()
    crouch = t > 2.5
    error = np.abs(com[crouch, 2] - ref[crouch])
    print(f'crouch-and-rise: max |CoM z error| {1e3 * error.max():.1f} mm')
    assert error.max() < COM_ERROR_BOUND
    assert com[(t > 3.6) & (t < 4.0), 2].max() < com[0, 2] - 0.035
    assert abs(com[-1, 2] - com[0, 2]) < 0.01
