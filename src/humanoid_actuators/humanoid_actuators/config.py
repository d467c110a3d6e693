"""Reading and validating the actuator configuration (config/actuators.yaml).

The configuration is checked once, when a model is built, and turned into frozen dataclasses; a bad
value raises ValueError naming the key path (e.g. ``modules.U10.phase_resistance_ohm``), so a typo
fails at start-up and not as a NaN in the middle of a simulation.

Layout (units in the key names; see config/actuators.yaml for the values and their derivation)::

    motor_efficiency: float in (0, 1]
    coulomb_velocity_scale_rad_s: float > 0
    battery: {full_voltage_v, floor_fraction, internal_resistance_ohm}
    modules: {<name>: {gear_ratio, pole_pairs, flux_linkage_wb, phase_resistance_ohm,
                       inductance_h, current_limit_a, saturation_current_a (or null),
                       saturated_slope_ratio, gearbox_torque_limit_nm, output_inertia_kgm2,
                       damping_nms_per_rad, coulomb_friction_nm}}
    joints: {<every name of humanoid_description.joints.JOINT_NAMES>: {module, belt_ratio}}
"""

import math
from dataclasses import dataclass
from types import MappingProxyType

import yaml
from humanoid_description.joints import JOINT_NAMES
from humanoid_description.parameters import config_path

CONFIG_FILE_NAME = 'actuators.yaml'

_TOP_LEVEL_KEYS = ('motor_efficiency', 'coulomb_velocity_scale_rad_s', 'battery', 'modules',
                   'joints')
_BATTERY_KEYS = ('full_voltage_v', 'floor_fraction', 'internal_resistance_ohm')
_MODULE_KEYS = ('gear_ratio', 'pole_pairs', 'flux_linkage_wb', 'phase_resistance_ohm',
                'inductance_h', 'current_limit_a', 'saturation_current_a',
                'saturated_slope_ratio', 'gearbox_torque_limit_nm', 'output_inertia_kgm2',
                'damping_nms_per_rad', 'coulomb_friction_nm')
_JOINT_KEYS = ('module', 'belt_ratio')


@dataclass(frozen=True)
class BatterySpec:
    """Battery pack of eq. (5): no-load (full) voltage, the 50 % floor and the impedance R_b."""

    full_voltage: float
    floor_fraction: float
    internal_resistance: float


@dataclass(frozen=True)
class ModuleSpec:
    """One motor module (motor + planetary gearbox), motor-side electrical constants.

    ``saturation_current`` is None for a module whose torque-current curve stays linear up to its
    current limit (the U12).
    """

    name: str
    gear_ratio: float
    pole_pairs: int
    flux_linkage: float
    phase_resistance: float
    inductance: float
    current_limit: float
    saturation_current: float | None
    saturated_slope_ratio: float
    gearbox_torque_limit: float
    output_inertia: float
    damping: float
    coulomb_friction: float


@dataclass(frozen=True)
class JointSpec:
    """Which module drives a joint and the extra belt reduction after the module (1 for none)."""

    name: str
    module: str
    belt_ratio: float


@dataclass(frozen=True)
class ActuatorConfig:
    """The whole validated configuration: ``modules`` read-only, ``joints`` in JOINT_NAMES order."""

    motor_efficiency: float
    coulomb_velocity_scale: float
    battery: BatterySpec
    modules: dict
    joints: tuple


def _mapping(value, path):
    if not isinstance(value, dict):
        raise ValueError(f'{path} must be a mapping, got {type(value).__name__}')
    return value


def _check_keys(mapping, expected, path):
    missing = [k for k in expected if k not in mapping]
    if missing:
        raise ValueError(f'{path}.{missing[0]}: missing key (required: {", ".join(expected)})')
    unknown = [k for k in mapping if k not in expected]
    if unknown:
        raise ValueError(
            f'{path}.{unknown[0]}: unknown key (expected one of {", ".join(expected)})')


def _number(mapping, key, path, *, low=0.0, high=math.inf, low_inclusive=False):
    """A finite real number in (low, high] (or [low, high] with low_inclusive)."""
    value = mapping[key]
    full = f'{path}.{key}'
    # bool is an int subclass; a YAML 'yes' must not pass as 1.0.
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ValueError(f'{full} must be a number, got {value!r}')
    value = float(value)
    too_low = value < low if low_inclusive else value <= low
    if not math.isfinite(value) or too_low or value > high:
        bracket = '[' if low_inclusive else '('
        raise ValueError(f'{full} must be in {bracket}{low}, {high}], got {value!r}')
    return value


def _parse_battery(raw):
    path = 'battery'
    raw = _mapping(raw, path)
    _check_keys(raw, _BATTERY_KEYS, path)
    return BatterySpec(
        full_voltage=_number(raw, 'full_voltage_v', path),
        floor_fraction=_number(raw, 'floor_fraction', path, high=1.0),
        internal_resistance=_number(raw, 'internal_resistance_ohm', path),
    )


def _parse_module(name, raw):
    path = f'modules.{name}'
    raw = _mapping(raw, path)
    _check_keys(raw, _MODULE_KEYS, path)
    pole_pairs = raw['pole_pairs']
    if isinstance(pole_pairs, bool) or not isinstance(pole_pairs, int) or pole_pairs < 1:
        raise ValueError(f'{path}.pole_pairs must be a positive integer, got {pole_pairs!r}')
    current_limit = _number(raw, 'current_limit_a', path)
    if raw['saturation_current_a'] is None:
        saturation_current = None
    else:
        saturation_current = _number(raw, 'saturation_current_a', path)
        if saturation_current >= current_limit:
            raise ValueError(
                f'{path}.saturation_current_a ({saturation_current}) must be below '
                f'current_limit_a ({current_limit}); use null for a module that never saturates')
    return ModuleSpec(
        name=name,
        gear_ratio=_number(raw, 'gear_ratio', path),
        pole_pairs=pole_pairs,
        flux_linkage=_number(raw, 'flux_linkage_wb', path),
        phase_resistance=_number(raw, 'phase_resistance_ohm', path),
        inductance=_number(raw, 'inductance_h', path, low_inclusive=True),
        current_limit=current_limit,
        saturation_current=saturation_current,
        saturated_slope_ratio=_number(raw, 'saturated_slope_ratio', path, high=1.0),
        gearbox_torque_limit=_number(raw, 'gearbox_torque_limit_nm', path),
        output_inertia=_number(raw, 'output_inertia_kgm2', path, low_inclusive=True),
        damping=_number(raw, 'damping_nms_per_rad', path, low_inclusive=True),
        coulomb_friction=_number(raw, 'coulomb_friction_nm', path, low_inclusive=True),
    )


def _parse_joints(raw, modules):
    path = 'joints'
    raw = _mapping(raw, path)
    for name in raw:
        if name not in JOINT_NAMES:
            raise ValueError(f'{path}.{name}: unknown joint (joints are {", ".join(JOINT_NAMES)})')
    joints = []
    for name in JOINT_NAMES:
        if name not in raw:
            raise ValueError(f'{path}.{name}: missing joint (every joint of JOINT_NAMES is needed)')
        joint_path = f'{path}.{name}'
        entry = _mapping(raw[name], joint_path)
        _check_keys(entry, _JOINT_KEYS, joint_path)
        module = entry['module']
        if module not in modules:
            raise ValueError(f'{joint_path}.module: unknown module {module!r} '
                             f'(modules are {", ".join(modules)})')
        # A belt may only reduce further; below 1 it would be a speed-up stage.
        belt_ratio = _number(entry, 'belt_ratio', joint_path, low=1.0, low_inclusive=True)
        joints.append(JointSpec(name=name, module=module, belt_ratio=belt_ratio))
    return tuple(joints)


def parse_config(raw):
    """Validate a configuration mapping (as read from YAML) into an ActuatorConfig.

    Raises ValueError naming the first bad key.
    """
    raw = _mapping(raw, 'config')
    _check_keys(raw, _TOP_LEVEL_KEYS, 'config')
    modules_raw = _mapping(raw['modules'], 'modules')
    if not modules_raw:
        raise ValueError('modules: at least one module is needed')
    modules = {str(name): _parse_module(str(name), spec) for name, spec in modules_raw.items()}
    return ActuatorConfig(
        motor_efficiency=_number(raw, 'motor_efficiency', 'config', high=1.0),
        coulomb_velocity_scale=_number(raw, 'coulomb_velocity_scale_rad_s', 'config'),
        battery=_parse_battery(raw['battery']),
        modules=MappingProxyType(modules),
        joints=_parse_joints(raw['joints'], modules),
    )


def read_config_file(path):
    """The raw mapping of a YAML configuration file (not yet validated)."""
    with open(path, encoding='utf-8') as stream:
        return yaml.safe_load(stream)


def default_config_path():
    """Path of config/actuators.yaml as installed to this package's share/ (or in
    $HUMANOID_CONFIG_DIR when set): humanoid_description.parameters.config_path."""
    return config_path(CONFIG_FILE_NAME)
