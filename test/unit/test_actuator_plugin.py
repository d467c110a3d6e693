"""The compiled actuator/battery plugin against the numpy model it reproduces, and its fallback.

The reference is the numpy model itself: the PD law, ActuatorModel.clip, Battery.power_drawn
and Battery.bus_state, as the simulator called them before the plugin. The compiled extension
must be built (scripts/setup.sh); these tests fail, not skip, without it.
"""

import logging

import numpy as np
import pytest
from humanoid_actuators import load_default_battery, load_default_model
from humanoid_actuators import plugin as plugin_module
from humanoid_actuators.plugin import ENV_VARIABLE, ActuatorPlugin

RTOL = 1e-12
ATOL = 1e-10  # N m / W: torques near zero (at the no-load speed) have no relative scale
CASES = 3000


@pytest.fixture(scope='module')
def model():
    return load_default_model()


@pytest.fixture(scope='module')
def battery():
    return load_default_battery()


@pytest.fixture(scope='module')
def compiled(model, battery):
    return ActuatorPlugin(model, battery, use_compiled=True)


def random_cases(model, count, seed):
    """(q, qd, q_des, qd_des, tau_ff, kp, kd, damping, bus_voltage) over the whole range.

    Speeds up to 3x the no-load speed of either sign (some exactly zero), bus voltages 30-60 V,
    commands from gentle to far beyond the limits, one case in four in damping mode.
    """
    rng = np.random.default_rng(seed)
    count_joints = len(model.joint_names)
    no_load = model.no_load_speed()
    peak = model.peak_torque
    for _ in range(count):
        def joints(low, high):
            return rng.uniform(low, high, count_joints)
        scale = rng.choice([0.05, 0.5, 1.0, 3.0])
        qd = no_load * joints(-scale, scale)
        qd[rng.random(count_joints) < 0.1] = 0.0
        yield (joints(-1.5, 1.5), qd, joints(-1.5, 1.5), joints(-10.0, 10.0),
               peak * joints(-1.5, 1.5), joints(0.0, 1000.0), joints(0.0, 30.0),
               bool(rng.random() < 0.25), float(rng.uniform(30.0, 60.0)))


def numpy_reference(model, battery, q, qd, q_des, qd_des, tau_ff, kp, kd, damping, bus_voltage):
    """The per-physics-step plugin as numpy calls (the simulator's code before the plugin)."""
    tau = -kd * qd if damping else tau_ff + kp * (q_des - q) + kd * (qd_des - qd)
    applied, saturated = model.clip(tau, qd, bus_voltage)
    power = battery.power_drawn(qd, applied)
    state = battery.bus_state(power)
    return tau, applied, saturated, power, state.voltage, state.floor_active


def assert_same(result, reference):
    tau, applied, saturated, power, voltage, floor_active = result
    ref_tau, ref_applied, ref_saturated, ref_power, ref_voltage, ref_floor = reference
    np.testing.assert_allclose(tau, ref_tau, rtol=RTOL, atol=ATOL)
    np.testing.assert_allclose(applied, ref_applied, rtol=RTOL, atol=ATOL)
    np.testing.assert_array_equal(saturated, ref_saturated)
    assert power == pytest.approx(ref_power, rel=RTOL, abs=ATOL)
    assert voltage == pytest.approx(ref_voltage, rel=RTOL)
    assert floor_active == ref_floor
    assert isinstance(power, float) and isinstance(voltage, float)
    assert isinstance(floor_active, bool)


def test_the_extension_is_built_and_used_by_default(model, battery, monkeypatch):
    monkeypatch.delenv(ENV_VARIABLE, raising=False)
    assert ActuatorPlugin(model, battery).compiled, 'run scripts/setup.sh to build it'


def test_compiled_equals_numpy_on_random_inputs(model, battery, compiled):
    floor_cases = regenerating = damping_cases = 0
    for case in random_cases(model, CASES, seed=1):
        counts = np.zeros(len(model.joint_names), dtype=np.int64)
        result = compiled.step(*case, saturated_steps=counts)
        reference = numpy_reference(model, battery, *case)
        assert_same(result, reference)
        np.testing.assert_array_equal(counts, reference[2])
        floor_cases += result[5]
        regenerating += result[3] <= 0.0
        damping_cases += case[7]
    # The cases reach every branch of eq. (5) and both command modes.
    assert 0 < floor_cases < CASES and 0 < regenerating < CASES and damping_cases > 0


def test_clipped_torque_is_the_exact_interval_end(model, compiled):
    """A command far outside the interval lands on its end: the bounds equal torque_limits."""
    count = len(model.joint_names)
    zeros = np.zeros(count)
    big = np.full(count, 1e6)
    for q, qd, *_, bus_voltage in random_cases(model, 1000, seed=2):
        tau_min, tau_max = model.torque_limits(qd, bus_voltage)
        for tau_ff, end in ((big, tau_max), (-big, tau_min)):
            applied = compiled.step(q, qd, zeros, zeros, tau_ff, zeros, zeros, False,
                                    bus_voltage)[1]
            np.testing.assert_allclose(applied, end, rtol=RTOL, atol=ATOL)


def test_numpy_path_equals_the_model(model, battery):
    plugin = ActuatorPlugin(model, battery, use_compiled=False)
    assert not plugin.compiled
    for case in random_cases(model, 200, seed=3):
        assert_same(plugin.step(*case), numpy_reference(model, battery, *case))


def test_environment_variable_forces_the_numpy_path(model, battery, monkeypatch):
    monkeypatch.setenv(ENV_VARIABLE, 'numpy')
    assert not ActuatorPlugin(model, battery).compiled


def test_missing_extension_falls_back_with_one_warning(model, battery, monkeypatch, caplog):
    monkeypatch.setattr(plugin_module, '_plugin_fast', None)
    monkeypatch.setattr(plugin_module, '_IMPORT_ERROR', 'No module named _plugin_fast')
    monkeypatch.setattr(plugin_module, '_warned', False)
    monkeypatch.delenv(ENV_VARIABLE, raising=False)
    with caplog.at_level(logging.WARNING, logger=plugin_module.__name__):
        plugins = [ActuatorPlugin(model, battery) for _ in range(3)]
    assert not any(plugin.compiled for plugin in plugins)
    assert len(caplog.records) == 1 and 'numpy' in caplog.records[0].getMessage()
    case = next(random_cases(model, 1, seed=4))
    assert_same(plugins[0].step(*case), numpy_reference(model, battery, *case))
    with pytest.raises(RuntimeError):
        ActuatorPlugin(model, battery, use_compiled=True)


def test_other_array_types_take_the_numpy_path(model, battery, compiled):
    q, qd, q_des, qd_des, tau_ff, kp, kd, damping, bus_voltage = next(
        random_cases(model, 1, seed=5))
    reference = numpy_reference(model, battery, q, qd, q_des, qd_des, tau_ff, kp, kd, False,
                                bus_voltage)
    # Lists, an integer gain array, a strided view: not what the extension takes.
    strided_qd = np.repeat(qd, 2)[::2]
    result = compiled.step(list(q), strided_qd, q_des, qd_des, tau_ff,
                           np.round(kp).astype(int), kd, False, bus_voltage)
    integer_reference = numpy_reference(model, battery, q, qd, q_des, qd_des, tau_ff,
                                        np.round(kp), kd, False, bus_voltage)
    assert_same(result, integer_reference)
    assert_same(compiled.step(q, qd, q_des, qd_des, tau_ff, kp, kd, False, bus_voltage),
                reference)


def test_outputs_are_preallocated_buffers(model, compiled):
    first, second = random_cases(model, 2, seed=6)
    a = compiled.step(*first)
    b = compiled.step(*second)
    assert all(x is y for x, y in zip(a[:3], b[:3]))


def test_nan_command_is_flagged_and_nan_power_raises(model, battery, compiled):
    good, bad = random_cases(model, 2, seed=7)
    bad = list(bad)
    bad[4] = bad[4].copy()
    bad[4][3] = np.nan  # tau_ff
    bad[7] = False
    for plugin in (compiled, ActuatorPlugin(model, battery, use_compiled=False)):
        requested, applied, saturated = plugin.step(*good)[:3]
        counts = np.zeros(len(model.joint_names), dtype=np.int64)
        with pytest.raises(ValueError, match='power must be finite'):
            plugin.step(*bad, saturated_steps=counts)
        assert counts[3] == 1
        assert np.isnan(requested[3]) and np.isnan(applied[3]) and saturated[3]


def test_simulator_runs_the_same_with_either_path(model, battery, monkeypatch):
    """A drop under stiff PD (clip and droop engaged): the same trajectory on both paths."""
    from humanoid_description.poses import pose_joint_positions
    from humanoid_sim.simulator import HumanoidSimulator, JointCommandArrays

    count = len(model.joint_names)
    runs = []
    for setting in ('', 'numpy'):
        monkeypatch.setenv(ENV_VARIABLE, setting)
        sim = HumanoidSimulator(model, battery, 'flat')
        assert sim._plugin.compiled == (setting != 'numpy')
        sim.reset('stand', base_position=sim.base_position + [0.0, 0.0, 0.3])
        sim.set_command(JointCommandArrays(pose_joint_positions('stand'), np.zeros(count),
                                           np.zeros(count), np.full(count, 600.0),
                                           np.full(count, 12.0)))
        voltages = []
        for _ in range(600):
            sim.physics_step()
            voltages.append(sim.bus_voltage)
        runs.append((sim.data.qpos.copy(), sim.tau_applied.copy(), sim.saturated_steps.copy(),
                     np.array(voltages)))
    (qpos, tau, steps, voltages), (qpos_np, tau_np, steps_np, voltages_np) = runs
    assert steps.sum() > 0 and voltages.min() < battery.full_voltage
    np.testing.assert_allclose(qpos, qpos_np, rtol=0.0, atol=1e-9)
    np.testing.assert_allclose(tau, tau_np, rtol=0.0, atol=1e-6)
    np.testing.assert_array_equal(steps, steps_np)
    np.testing.assert_allclose(voltages, voltages_np, rtol=RTOL)
