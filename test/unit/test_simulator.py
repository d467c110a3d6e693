"""The simulator library: standing under PD, the actuator clip at every step, bad commands."""
import numpy as np
import pytest

from humanoid_actuators import load_default_battery, load_default_model
from humanoid_description.joints import JOINT_NAMES, LEG_JOINTS, NUM_JOINTS
from humanoid_description.poses import pose_joint_positions
from humanoid_sim.simulator import (HumanoidSimulator, JointCommandArrays, Perturbation,
                                    validate_command)

LEG = np.array([name.split('_', 1)[1] in LEG_JOINTS for name in JOINT_NAMES])


def pd_command(pose, leg_kp=300.0, leg_kd=6.0):
    kp = np.where(LEG, leg_kp, 20.0)
    kd = np.where(LEG, leg_kd, 0.5)
    zeros = np.zeros(NUM_JOINTS)
    return JointCommandArrays(pose_joint_positions(pose), zeros, zeros, kp, kd)


@pytest.fixture(scope='module')
def sim():
    return HumanoidSimulator(load_default_model(), load_default_battery(), 'flat')


def test_stands_ten_seconds_under_pd_in_a_crouch(sim):
    sim.reset('crouch')
    sim.set_command(pd_command('crouch', leg_kp=500.0, leg_kd=10.0))
    start_height = sim.base_position[2]
    heights = []
    for _ in range(5000):  # 10 s at 500 Hz
        sim.step_tick()
        heights.append(sim.base_position[2])
    assert sim.time == pytest.approx(10.0, abs=1e-6)
    assert np.max(np.abs(np.array(heights) - start_height)) < 0.02
    assert sim.foot_contacts.all()
    assert sim.non_foot_contacts() == []
    tilt = np.arccos(np.clip(sim.base_rotation[2, 2], -1, 1))
    assert tilt < 0.05


def test_drop_engages_the_clip_and_torque_stays_inside_the_interval(sim):
    sim.reset('stand')
    position = sim.base_position
    sim.reset('stand', base_position=position + [0, 0, 0.3])
    sim.set_command(pd_command('stand', leg_kp=600.0, leg_kd=12.0))
    saturated_any = np.zeros(NUM_JOINTS, dtype=bool)
    worst_excess = 0.0
    for _ in range(1500):  # 1.5 s of physics steps, checked one by one
        qd = sim.joint_velocities
        bus = sim.bus_voltage
        sim.physics_step()
        tau_min, tau_max = sim.actuators.torque_limits(qd, bus)
        excess = np.maximum(sim.tau_applied - tau_max, tau_min - sim.tau_applied)
        worst_excess = max(worst_excess, float(excess.max()))
        saturated_any |= sim.saturated
        requested_out = (sim.tau_requested > tau_max + 1e-9) | (sim.tau_requested
                                                                < tau_min - 1e-9)
        np.testing.assert_array_equal(sim.saturated, requested_out)
    assert worst_excess <= 1e-9
    assert saturated_any.any(), 'a 0.3 m drop under stiff PD must saturate some joint'
    assert sim.bus_voltage >= sim.battery.floor_voltage


def test_plugin_off_applies_the_raw_torque():
    sim = HumanoidSimulator(load_default_model(), load_default_battery(), 'flat',
                            actuator_plugin=False)
    sim.reset('stand')
    command = pd_command('stand')
    command.tau_ff = np.full(NUM_JOINTS, 500.0)
    sim.set_command(command)
    sim.physics_step()
    assert sim.tau_applied.max() > 400.0


@pytest.mark.parametrize('field, value, message', [
    ('q_des', np.zeros(NUM_JOINTS - 1), 'entries'),
    ('tau_ff', np.r_[np.zeros(NUM_JOINTS - 1), np.nan], 'NaN'),
    ('qd_des', np.r_[np.zeros(NUM_JOINTS - 1), np.inf], 'NaN or inf'),
    ('kp', np.r_[-1.0, np.zeros(NUM_JOINTS - 1)], 'negative'),
    ('kd', np.r_[np.zeros(NUM_JOINTS - 1), -0.1], 'negative'),
])
def test_bad_commands_are_rejected_and_the_last_good_one_kept(sim, field, value, message):
    sim.reset('stand')
    good = pd_command('stand')
    sim.set_command(good)
    bad = pd_command('stand')
    setattr(bad, field, value)
    with pytest.raises(ValueError, match=message):
        validate_command(bad)
    with pytest.raises(ValueError):
        sim.set_command(bad)
    assert sim.command is good


def test_push_is_an_impulse(sim):
    sim.reset('stand')
    sim.set_command(pd_command('stand'))
    sim.step_tick()
    mass = sum(sim.model.body_mass)
    before = sim.data.qvel[1]
    sim.apply_push('base', [0.0, 5.0, 0.0], 0.01)
    for _ in range(10):
        sim.physics_step()
    # 5 N s on 21 kg: about 0.24 m/s sideways at the base (less: the feet hold on).
    assert 0.05 < sim.data.qvel[1] - before < 5.0 / mass * 1.5
    with pytest.raises(ValueError):
        sim.apply_push('no_such_body', [1, 0, 0], 0.01)


def test_a_tick_is_read_once_however_often_its_state_is_sent():
    # The sim node re-sends a tick's state while it waits for a controller, as often as the
    # machine's load makes it: the same seed must give the same readings whatever the count.
    def readings(reads_per_tick):
        sim = HumanoidSimulator(load_default_model(), load_default_battery(), 'flat',
                                rng=np.random.default_rng(7),
                                perturbation=Perturbation(0.05, (0.6, 1.0), 0.002, 0.004))
        sim.reset('stand')
        sim.set_command(pd_command('stand'))
        seen = []
        for _ in range(40):
            first = sim.measured_joint_positions(), sim.measured_foot_contacts()
            for _ in range(reads_per_tick - 1):
                np.testing.assert_array_equal(sim.measured_joint_positions(), first[0])
                np.testing.assert_array_equal(sim.measured_foot_contacts(), first[1])
            seen.append(np.concatenate([first[0], first[1]]))
            sim.step_tick()
        return np.array(seen)

    once = readings(1)
    np.testing.assert_array_equal(readings(4), once)
    # The noise is there: the readings are not the true angles.
    assert 0.0005 < np.std(once[:, :NUM_JOINTS] - np.median(once[:, :NUM_JOINTS], axis=0)) < 0.01
