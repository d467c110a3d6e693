"""Acceptance tests of humanoid_actuators: the paper's tables, Fig. 4's shape, eq. (4)-(5).

Run: PYTHONPATH=src/humanoid_actuators:src/humanoid_description .venv/bin/python -m pytest \
         test/unit/test_actuators.py
"""

import copy
import math
import shutil

import numpy as np
import pytest
from humanoid_actuators import (ActuatorModel, Battery, default_config_path, load_default_battery,
                                load_default_model, read_config_file)
from humanoid_description.joints import JOINT_NAMES

TOLERANCE = 0.03  # the 3 %
NOMINAL_BUS = 60.0

# Table I of the paper (docs/robot_model.md): joint -> (max torque N m, max speed at 60 V rad/s).
TABLE = {
    'hip_yaw': (33.6, 55.0),
    'hip_abad': (33.6, 55.0),
    'hip_pitch': (68.0, 45.0),
    'knee': (136.0, 22.5),
    'ankle': (52.2, 35.0),
    'shoulder_abad': (33.6, 55.0),
    'shoulder_pitch': (33.6, 55.0),
    'elbow': (52.2, 35.0),
}
U10_SATURATION_TORQUE = 31.0  # Fig. 4 / Section II-B, at the module output
U12_GEARBOX_LIMIT = 68.0


def joint_type(name):
    """'left_hip_yaw' -> 'hip_yaw'."""
    return name.split('_', 1)[1]


TABLE_TORQUE = np.array([TABLE[joint_type(name)][0] for name in JOINT_NAMES])
TABLE_SPEED = np.array([TABLE[joint_type(name)][1] for name in JOINT_NAMES])


@pytest.fixture(scope='module')
def model():
    return load_default_model()


@pytest.fixture(scope='module')
def raw_config():
    return read_config_file(default_config_path())


def speeds_times(fractions, per_joint):
    """Batch of joint velocities: row k is fractions[k] * per_joint, shape (len, 16)."""
    return np.asarray(fractions)[:, None] * np.asarray(per_joint)[None, :]


# ---- tables ------------------------------------------------------------------------------

def test_joint_order_is_the_description_order(model):
    assert model.joint_names == JOINT_NAMES


@pytest.mark.parametrize('index', range(len(JOINT_NAMES)), ids=JOINT_NAMES)
def test_max_torque_matches_tables(model, index):
    tau_min, tau_max = model.torque_limits(np.zeros(16), NOMINAL_BUS)
    assert tau_max[index] == pytest.approx(TABLE_TORQUE[index], rel=TOLERANCE)
    assert tau_min[index] == pytest.approx(-TABLE_TORQUE[index], rel=TOLERANCE)


@pytest.mark.parametrize('index', range(len(JOINT_NAMES)), ids=JOINT_NAMES)
def test_no_load_speed_matches_tables(model, index):
    # Where the producible motoring torque reaches zero, found from torque_limits itself.
    fractions = np.linspace(0.8, 1.2, 4001)
    _, tau_max = model.torque_limits(speeds_times(fractions, TABLE_SPEED), NOMINAL_BUS)
    crossing = fractions[np.argmax(tau_max[:, index] <= 1e-9)] * TABLE_SPEED[index]
    assert tau_max[0, index] > 0.0
    assert crossing == pytest.approx(TABLE_SPEED[index], rel=TOLERANCE)
    assert model.no_load_speed(NOMINAL_BUS)[index] == pytest.approx(crossing, rel=1e-3)


def test_gear_ratios_and_reflected_inertia(model):
    expected_gear = {'hip_yaw': 6.0, 'hip_abad': 6.0, 'hip_pitch': 6.0, 'knee': 12.0,
                     'ankle': 9.33, 'shoulder_pitch': 6.0, 'shoulder_abad': 6.0, 'elbow': 9.33}
    expected_inertia = {'hip_yaw': 0.0023, 'hip_abad': 0.0023, 'hip_pitch': 0.02,
                        'knee': 0.02 * 2.0 ** 2, 'ankle': 0.0023 * 1.555 ** 2,
                        'shoulder_pitch': 0.0023, 'shoulder_abad': 0.0023,
                        'elbow': 0.0023 * 1.555 ** 2}
    for index, name in enumerate(JOINT_NAMES):
        assert model.gear_ratio[index] == pytest.approx(expected_gear[joint_type(name)], rel=1e-3)
        assert model.reflected_inertia[index] == pytest.approx(
            expected_inertia[joint_type(name)], rel=1e-9)
    assert model.nominal_bus_voltage == NOMINAL_BUS


# ---- shape of the torque-speed curve (Fig. 4) ---------------------------------------------

@pytest.mark.parametrize('index', range(len(JOINT_NAMES)), ids=JOINT_NAMES)
def test_torque_flat_to_a_knee_then_falls_to_zero_at_no_load(model, index):
    no_load = model.no_load_speed(NOMINAL_BUS)
    fractions = np.linspace(0.0, 1.0, 2001)
    _, tau_max = model.torque_limits(speeds_times(fractions, no_load), NOMINAL_BUS)
    curve = tau_max[:, index]
    peak = curve[0]
    flat = curve >= peak * (1.0 - 1e-12)
    knee_fraction = fractions[np.argmin(flat)]
    # Flat part: one contiguous run from zero speed up to a knee in the 40-60 % design band.
    assert np.all(flat[fractions < knee_fraction])
    assert not np.any(flat[fractions > knee_fraction])
    assert 0.4 <= knee_fraction <= 0.6
    # Beyond the knee strictly falling, down to zero at the no-load speed.
    beyond = curve[fractions >= knee_fraction]
    assert np.all(np.diff(beyond) < 0.0)
    assert abs(curve[-1]) <= 1e-9 * peak
    assert model.knee_speed(NOMINAL_BUS)[index] / no_load[index] == pytest.approx(
        knee_fraction, abs=1e-3)


def test_braking_torque_exceeds_motoring_near_no_load(model):
    # The exact dq voltage keeps the sign coupling: braking is not back-EMF limited here.
    no_load = model.no_load_speed(NOMINAL_BUS)
    tau_min, tau_max = model.torque_limits(0.9 * no_load, NOMINAL_BUS)
    assert np.all(-tau_min > 2.0 * tau_max)
    tau_min, tau_max = model.torque_limits(no_load, NOMINAL_BUS)
    np.testing.assert_allclose(tau_min, -model.peak_torque, rtol=1e-12)
    np.testing.assert_allclose(tau_max, 0.0, atol=1e-9)


def test_interval_is_odd_in_velocity(model):
    velocity = speeds_times(np.linspace(-1.3, 1.3, 27), model.no_load_speed())
    tau_min, tau_max = model.torque_limits(velocity, 47.0)
    mirrored_min, mirrored_max = model.torque_limits(-velocity, 47.0)
    np.testing.assert_allclose(tau_min, -mirrored_max, atol=1e-12)
    assert np.all(tau_min <= tau_max)


def test_above_no_load_speed_the_back_emf_brakes(model):
    no_load = model.no_load_speed(NOMINAL_BUS)
    tau_min, tau_max = model.torque_limits(1.1 * no_load, NOMINAL_BUS)
    assert np.all(tau_max < 0.0)
    np.testing.assert_allclose(tau_min, -model.peak_torque, rtol=1e-12)
    # Far overspeed (negative discriminant) and a dead bus stay finite and ordered.
    with np.errstate(all='raise'):
        for velocity, bus in ((30.0 * no_load, 60.0), (-30.0 * no_load, 60.0),
                              (0.5 * no_load, 0.0)):
            tau_min, tau_max = model.torque_limits(velocity, bus)
            assert np.all(np.isfinite(tau_min) & np.isfinite(tau_max) & (tau_min <= tau_max))


def test_bound_current_sits_on_the_voltage_limit(model):
    no_load = model.no_load_speed(NOMINAL_BUS)
    knee = model.knee_speed(NOMINAL_BUS)
    phase_limit = NOMINAL_BUS / math.sqrt(3.0)
    between = 0.5 * (knee + no_load)
    _, i_max = model.current_limits(between, NOMINAL_BUS)
    np.testing.assert_allclose(model.stator_voltage(i_max, between), phase_limit, rtol=1e-9)
    _, i_max = model.current_limits(0.5 * knee, NOMINAL_BUS)
    np.testing.assert_allclose(i_max, model.current_limit, rtol=1e-12)
    assert np.all(model.stator_voltage(i_max, 0.5 * knee) < phase_limit)


def test_exact_voltage_is_eq2_plus_the_cross_term(model):
    # |v|^2 = V_s(eq. 2)^2 + 2 R w_e lambda i_q with i_d = 0.
    modules = [model.config.modules[name] for name in model.module_names]
    resistance = np.array([m.phase_resistance for m in modules])
    flux = np.array([m.flux_linkage for m in modules])
    pole_pairs = np.array([m.pole_pairs for m in modules])
    velocity = np.linspace(-40.0, 40.0, 16)
    current = np.linspace(30.0, -30.0, 16)
    electrical_speed = velocity * model.gear_ratio * pole_pairs
    difference = (model.stator_voltage(current, velocity) ** 2
                  - model.stator_voltage_eq2(current, velocity) ** 2)
    np.testing.assert_allclose(difference, 2.0 * resistance * electrical_speed * flux * current,
                               rtol=1e-9, atol=1e-9)


# ---- saturation (Fig. 4 top) ---------------------------------------------------------------

def test_u10_torque_current_curve_saturates_near_31(model):
    for index, module in enumerate(model.module_names):
        if module != 'U10':
            continue
        belt = model.belt_ratio[index]
        currents = np.linspace(0.0, model.current_limit[index], 4001)
        batch = np.zeros((currents.size, 16))
        batch[:, index] = currents
        module_torque = model.electromagnetic_torque(batch)[:, index] / belt
        constant = module_torque[1] / currents[1]  # torque constant at small current
        bent = np.abs(module_torque - constant * currents) > 0.005 * constant * currents
        onset = module_torque[np.argmax(bent)]
        assert onset == pytest.approx(U10_SATURATION_TORQUE, rel=TOLERANCE)
        # Above the onset the curve keeps rising, at well under half the linear slope, to the
        # module's 33.6 N m maximum.
        above = currents >= currents[np.argmax(bent)]
        slope_above = np.diff(module_torque[above]) / np.diff(currents[above])
        assert np.all(slope_above > 0.0)
        assert np.all(slope_above < 0.5 * constant)
        assert module_torque[-1] == pytest.approx(33.6, rel=TOLERANCE)
        assert model.saturation_torque[index] / belt == pytest.approx(31.0, rel=TOLERANCE)


def test_u12_reaches_the_gearbox_limit_before_saturating(model):
    for index, module in enumerate(model.module_names):
        if module != 'U12':
            continue
        belt = model.belt_ratio[index]
        currents = np.linspace(0.0, model.current_limit[index], 101)
        batch = np.zeros((currents.size, 16))
        batch[:, index] = currents
        module_torque = model.electromagnetic_torque(batch)[:, index] / belt
        np.testing.assert_allclose(module_torque, model.torque_constant[index] / belt * currents,
                                   rtol=1e-12)
        assert module_torque[-1] == pytest.approx(U12_GEARBOX_LIMIT, rel=1e-9)
        # The gearbox, not the driver, limits: the driver could push more current.
        assert model.current_limit[index] < model.config.modules['U12'].current_limit
        assert math.isinf(model.saturation_torque[index])


# ---- battery, eq. (4)-(5) -------------------------------------------------------------------

def test_eq5_against_hand_computation():
    battery = Battery(full_voltage=60.0, floor_fraction=0.5, internal_resistance=0.15,
                      motor_efficiency=0.7)
    # 3 kW: 60^2 - 4 * 3000 * 0.15 = 1800; (60 + 42.4264) / 2 = 51.2132 V.
    assert battery.bus_voltage(3000.0) == pytest.approx(51.2132034356, rel=1e-10)
    state = battery.bus_state(3000.0)
    assert not state.floor_active
    # From a partly discharged pack: 50^2 - 4 * 3500 * 0.15 = 400; (50 + 20) / 2 = 35 V.
    assert battery.bus_voltage(3500.0, v_init=50.0) == pytest.approx(35.0, rel=1e-12)
    assert battery.bus_voltage(0.0) == 60.0


def test_non_finite_power_is_rejected():
    with pytest.raises(ValueError, match='power'):
        Battery(60.0, 0.5, 0.15, 0.7).bus_voltage(float('nan'))


def test_default_battery_numbers():
    battery = load_default_battery()
    assert battery.full_voltage == 60.0
    assert battery.floor_voltage == 30.0
    assert 0.1 <= battery.internal_resistance <= 0.2


def test_bus_clamps_at_the_30_volt_floor():
    battery = Battery(60.0, 0.5, 0.15, 0.7)
    # Negative discriminant: more than 60^2 / (4 * 0.15) = 6 kW.
    assert battery.max_power() == pytest.approx(6000.0)
    state = battery.bus_state(7000.0)
    assert state.voltage == 30.0 and state.floor_active
    # Real root below the floor: from 50 V, 4.1 kW gives (50 + sqrt(40)) / 2 = 28.16 V < 30 V.
    state = battery.bus_state(4100.0, v_init=50.0)
    assert state.voltage == 30.0 and state.floor_active
    assert battery.floor_active(4100.0, v_init=50.0)
    assert not battery.floor_active(3900.0, v_init=50.0)


def test_regeneration_does_not_raise_the_bus():
    battery = Battery(60.0, 0.5, 0.15, 0.7)
    assert battery.bus_state(-2000.0) == (60.0, False)
    assert battery.bus_voltage(-2000.0, v_init=55.0) == 55.0


def test_eq5_root_is_the_source_behind_its_impedance():
    battery = Battery(60.0, 0.5, 0.15, 0.7)
    for power in np.linspace(10.0, 5990.0, 25):
        voltage = battery.bus_voltage(power)
        current = power / voltage
        assert voltage == pytest.approx(60.0 - current * 0.15, rel=1e-9)


def test_power_drawn_motoring_and_braking():
    battery = Battery(60.0, 0.5, 0.15, 0.7)
    velocity = np.zeros(16)
    torque = np.zeros(16)
    velocity[:3] = [2.0, -3.0, 4.0]
    torque[:3] = [10.0, 5.0, -1.0]
    # Motoring 20 W -> 20 / 0.7 drawn; braking -15 W and -4 W -> 0.7 x -19 W returned.
    expected = 20.0 / 0.7 - 0.7 * 19.0
    assert battery.power_drawn(velocity, torque) == pytest.approx(expected, rel=1e-12)
    batch = battery.power_drawn(np.stack([velocity, -velocity]), np.stack([torque, torque]))
    np.testing.assert_allclose(batch, [expected, 19.0 / 0.7 - 0.7 * 20.0], rtol=1e-12)


# ---- bus sag, clipping ----------------------------------------------------------------------

def test_interval_shrinks_as_the_bus_sags(model):
    mid_speed = 0.5 * model.no_load_speed(NOMINAL_BUS)
    for velocity in (mid_speed, -mid_speed):
        low_60, high_60 = model.torque_limits(velocity, 60.0)
        low_40, high_40 = model.torque_limits(velocity, 40.0)
        low_30, high_30 = model.torque_limits(velocity, 30.0)
        assert np.all(high_40 - low_40 < high_60 - low_60 - 1.0)
        assert np.all(high_30 - low_30 < high_40 - low_40 - 1.0)
        assert np.all((low_40 >= low_60) & (high_40 <= high_60))
    # At 40 V the 60 V mid speed is 75 % of the no-load speed: motoring torque well down.
    _, high_40 = model.torque_limits(mid_speed, 40.0)
    assert np.all(high_40 < 0.8 * model.peak_torque)


def test_clip_stays_inside_the_interval_and_flags(model):
    rng = np.random.default_rng(7)
    no_load = model.no_load_speed(NOMINAL_BUS)
    for _ in range(200):
        velocity = rng.uniform(-1.2, 1.2, 16) * no_load
        command = rng.uniform(-1.5, 1.5, 16) * model.peak_torque
        bus = rng.uniform(30.0, 60.0)
        applied, saturated = model.clip(command, velocity, bus)
        tau_min, tau_max = model.torque_limits(velocity, bus)
        assert np.all((tau_min <= applied) & (applied <= tau_max))
        np.testing.assert_array_equal(saturated, (command < tau_min) | (command > tau_max))
        np.testing.assert_array_equal(applied[~saturated], command[~saturated])
        assert saturated.dtype == bool
    applied, saturated = model.clip(np.zeros(16), np.zeros(16), NOMINAL_BUS)
    assert not saturated.any() and not applied.any()


def test_clip_flags_a_nan_command(model):
    command = np.zeros(16)
    command[3] = np.nan
    applied, saturated = model.clip(command, np.zeros(16), NOMINAL_BUS)
    assert saturated[3] and np.isnan(applied[3])
    assert not saturated[np.arange(16) != 3].any()


def test_friction_opposes_motion(model):
    velocity = np.linspace(-5.0, 5.0, 16)
    friction = model.friction_torque(velocity)
    assert np.all(friction * velocity <= 0.0)
    assert np.all(model.damping > 0.0) and np.all(model.friction > 0.0)
    expected = -(model.damping * velocity + model.friction * np.tanh(velocity / 0.05))
    np.testing.assert_allclose(friction, expected, rtol=1e-12)


# ---- linear approximation for the planner -----------------------------------------------------

def assert_linear_inside_exact(model, linear, bus):
    no_load = model.no_load_speed(bus)
    velocity = speeds_times(np.linspace(-1.0, 1.0, 3001), no_load)
    exact_min, exact_max = model.torque_limits(velocity, bus)
    linear_min, linear_max = linear.interval(velocity)
    slack = 1e-9 * model.peak_torque
    assert np.all(linear_max <= exact_max + slack)
    assert np.all(linear_min >= exact_min - slack)
    assert np.all(linear_min <= linear_max + slack)
    return velocity, exact_max, linear_max


@pytest.mark.parametrize('bus, least_area', [(60.0, 0.95), (40.0, 0.9), (30.0, 0.9)])
def test_linear_approximation_lies_inside_the_exact_curve(model, bus, least_area):
    linear = model.linear_torque_speed_limits(bus)
    velocity, exact_max, linear_max = assert_linear_inside_exact(model, linear, bus)
    # Not trivially conservative: the same peak, and most of the exact motoring area (at 30 V
    # the U10 curve has almost no flat part and bends at the saturation: a line fits it worse).
    np.testing.assert_allclose(linear.peak_torque, exact_max[1500], rtol=1e-12)
    positive = velocity[:, 0] >= 0.0
    area_ratio = linear_max[positive].sum(axis=0) / exact_max[positive].sum(axis=0)
    assert np.all(area_ratio >= least_area)
    # Default constants: full braking torque up to the no-load speed, so no braking line.
    np.testing.assert_array_equal(linear.braking_slope, 0.0)


def test_linear_approximation_with_falling_braking_torque(raw_config):
    # A large inductance makes braking torque fall off too; the braking band must bound it.
    config = copy.deepcopy(raw_config)
    config['modules']['U12']['inductance_h'] = 200e-6
    model = ActuatorModel.from_config(config)
    linear = model.linear_torque_speed_limits()
    assert_linear_inside_exact(model, linear, NOMINAL_BUS)
    u12 = np.array([name == 'U12' for name in model.module_names])
    assert np.all(linear.braking_slope[u12] > 0.0)
    np.testing.assert_array_equal(linear.braking_slope[~u12], 0.0)


def test_linear_limits_are_the_documented_inequalities(model):
    linear = model.linear_torque_speed_limits()
    np.testing.assert_allclose(linear.intercept, linear.slope * linear.no_load_speed,
                               rtol=1e-12)
    np.testing.assert_allclose(linear.intercept - linear.slope * linear.knee_speed,
                               linear.peak_torque, rtol=1e-9)
    coefficients, bounds = linear.as_inequalities()
    assert coefficients.shape == (16, 6, 2) and bounds.shape == (16, 6)
    rng = np.random.default_rng(3)
    for _ in range(50):
        velocity = rng.uniform(-1.0, 1.0, 16) * linear.no_load_speed
        torque = rng.uniform(-1.2, 1.2, 16) * linear.peak_torque
        tau_min, tau_max = model.linear_limit_interval(velocity)
        inside_interval = (tau_min <= torque) & (torque <= tau_max)
        point = np.stack([torque, velocity], axis=1)[:, :, None]  # (16, 2, 1)
        inside_rows = np.all((coefficients @ point)[:, :, 0] <= bounds, axis=1)
        np.testing.assert_array_equal(inside_rows, inside_interval)
        bands = ((np.abs(torque) <= linear.peak_torque)
                 & (np.abs(torque + linear.slope * velocity) <= linear.intercept)
                 & (np.abs(torque - linear.braking_slope * velocity)
                    <= linear.braking_intercept))
        np.testing.assert_array_equal(inside_interval, bands)


# ---- vectorised API -----------------------------------------------------------------------

def test_batch_evaluation_matches_row_by_row(model):
    rng = np.random.default_rng(11)
    velocity = rng.uniform(-1.3, 1.3, (64, 16)) * model.no_load_speed()
    bus = rng.uniform(30.0, 60.0, (64, 1))
    command = rng.uniform(-1.5, 1.5, (64, 16)) * model.peak_torque
    batch_min, batch_max = model.torque_limits(velocity, bus)
    batch_applied, batch_saturated = model.clip(command, velocity, bus)
    assert batch_min.shape == batch_max.shape == (64, 16)
    for row in range(64):
        row_min, row_max = model.torque_limits(velocity[row], float(bus[row, 0]))
        np.testing.assert_array_equal(batch_min[row], row_min)
        np.testing.assert_array_equal(batch_max[row], row_max)
        applied, saturated = model.clip(command[row], velocity[row], float(bus[row, 0]))
        np.testing.assert_array_equal(batch_applied[row], applied)
        np.testing.assert_array_equal(batch_saturated[row], saturated)
    # Lists and integers are accepted too.
    as_list = model.torque_limits([0] * 16, 60)
    np.testing.assert_array_equal(as_list[1], model.peak_torque)


def test_model_arrays_are_read_only(model):
    with pytest.raises(ValueError):
        model.gear_ratio[0] = 1.0
    with pytest.raises(ValueError):
        model.peak_torque[0] = 1.0


# ---- configuration --------------------------------------------------------------------------

def _delete(path):
    def mutate(config):
        *parents, last = path.split('.')
        node = config
        for key in parents:
            node = node[key]
        del node[last]
    return mutate


def _set(path, value):
    def mutate(config):
        *parents, last = path.split('.')
        node = config
        for key in parents:
            node = node[key]
        node[last] = value
    return mutate


BAD_CONFIGS = [
    (_delete('modules.U10.flux_linkage_wb'), 'modules.U10.flux_linkage_wb'),
    (_set('modules.U12.phase_resistance_ohm', -0.1), 'modules.U12.phase_resistance_ohm'),
    (_set('modules.U10.inductance_h', float('nan')), 'modules.U10.inductance_h'),
    (_set('modules.U10.pole_pairs', 2.5), 'modules.U10.pole_pairs'),
    (_set('modules.U10.pole_pair', 20), 'modules.U10.pole_pair'),
    (_set('modules.U10.saturation_current_a', 50.0), 'modules.U10.saturation_current_a'),
    (_set('modules.U12.gearbox_torque_limit_nm', 'strong'), 'modules.U12.gearbox_torque_limit_nm'),
    (_set('joints.left_knee.module', 'U99'), 'joints.left_knee.module'),
    (_set('joints.left_ankle.belt_ratio', 0.5), 'joints.left_ankle.belt_ratio'),
    (_delete('joints.right_elbow'), 'joints.right_elbow'),
    (_set('joints.tail', {'module': 'U10', 'belt_ratio': 1.0}), 'joints.tail'),
    (_set('battery.floor_fraction', 1.5), 'battery.floor_fraction'),
    (_delete('battery.internal_resistance_ohm'), 'battery.internal_resistance_ohm'),
    (_set('motor_efficiency', True), 'motor_efficiency'),
    (_set('modules', []), 'modules'),
]


def test_constructor_wants_a_validated_config(raw_config):
    with pytest.raises(TypeError, match='from_config'):
        ActuatorModel(raw_config)


@pytest.mark.parametrize('mutate, key', BAD_CONFIGS, ids=[key for _, key in BAD_CONFIGS])
def test_config_validation_names_the_bad_key(raw_config, mutate, key):
    config = copy.deepcopy(raw_config)
    mutate(config)
    with pytest.raises(ValueError, match=key.replace('.', r'\.')):
        ActuatorModel.from_config(config)
    with pytest.raises(ValueError, match=key.replace('.', r'\.')):
        Battery.from_config(config)


def test_default_config_follows_the_environment_variable(tmp_path, monkeypatch, raw_config):
    shutil.copy(default_config_path(), tmp_path / 'actuators.yaml')
    text = (tmp_path / 'actuators.yaml').read_text(encoding='utf-8')
    (tmp_path / 'actuators.yaml').write_text(
        text.replace('internal_resistance_ohm: 0.15', 'internal_resistance_ohm: 0.125'),
        encoding='utf-8')
    monkeypatch.setenv('HUMANOID_CONFIG_DIR', str(tmp_path))
    assert default_config_path() == tmp_path / 'actuators.yaml'
    assert load_default_battery().internal_resistance == 0.125
    assert load_default_model().joint_names == JOINT_NAMES
    monkeypatch.setenv('HUMANOID_CONFIG_DIR', str(tmp_path / 'missing'))
    with pytest.raises(FileNotFoundError, match='HUMANOID_CONFIG_DIR'):
        load_default_model()
