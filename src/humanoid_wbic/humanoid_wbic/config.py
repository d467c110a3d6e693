"""WBIC controller parameters: flat ROS-parameter dictionary <-> checked dataclasses.

The ROS parameter file config/wbic.yaml (``wbic_node: ros__parameters:``) nests per-phase
groups; ROS flattens them to dotted names ('stand.tasks', 'landing.com_position.kp'). ``DEFAULTS``
lists every parameter with its default; ``controller_config(params)`` checks a flat dict and
returns a ``ControllerConfig`` (ValueError with the parameter's name on a bad value).
"""
from dataclasses import dataclass

import numpy as np

from humanoid_description.joints import NUM_JOINTS
from humanoid_wbic.touchdown_timing import HipOffsetSettings, TimingSettings
from humanoid_wbic.wbic import WbicSettings

TASK_NAMES = ('body_orientation', 'centroidal_momentum', 'com_position', 'foot_position',
              'joint_posture')
WBIC_PHASES = ('stand', 'takeoff', 'landing')

_LEG = [20.0, 20.0, 30.0, 30.0, 20.0]
_ARM = [10.0, 10.0, 10.0]
_PHASE_DEFAULTS = {
    'tasks': ['body_orientation', 'com_position', 'joint_posture'],
    'body_orientation.kp': [100.0, 100.0, 50.0],
    'body_orientation.kd': [20.0, 20.0, 14.0],
    'centroidal_momentum.kd': [10.0, 10.0, 10.0],
    'com_position.kp': [60.0, 60.0, 100.0],
    'com_position.kd': [15.0, 15.0, 20.0],
    'foot_position.kp': [100.0, 100.0, 100.0],
    'foot_position.kd': [20.0, 20.0, 20.0],
    'joint_posture.kp': [50.0] * NUM_JOINTS,
    'joint_posture.kd': [10.0] * NUM_JOINTS,
    'joint_kp': (_LEG + _ARM) * 2,
    'joint_kd': [1.0, 1.0, 1.5, 1.5, 1.0, 0.5, 0.5, 0.5] * 2,
    'force_weight': 1.0,
    'floating_base_weight': [100.0] * 6,
}

DEFAULTS = {
    'pinv_eps_kinematic': 1.0e-4,
    'pinv_eps_dynamic': 1.0e-4,
    'mu': 0.6,
    'fz_min': 0.0,
    'fz_max': 400.0,
    'stale_state_s': 0.02,
    'mpc_max_age_s': 0.25,
    'mpc_grace_s': 0.05,
    'max_delta_q': 0.5,
    'torque_limit_share': 0.95,
    'torque_limit_bus_voltage': 48.0,
    'damping_kd': [2.0, 2.0, 3.0, 3.0, 2.0, 1.0, 1.0, 1.0] * 2,
    'flight.joint_kp': [40.0, 40.0, 60.0, 60.0, 40.0, 20.0, 20.0, 20.0] * 2,
    'flight.joint_kd': [1.5, 1.5, 2.0, 2.0, 1.5, 0.8, 0.8, 0.8] * 2,
    'flight.foot_placement_hip_limit': 0.5,
    'flight.max_hip_adduction': 0.05,
    'flight.turn_sync_window_s': 0.06,
    'flight.turn_sync_min_angle': 4.0,
    'flight.feedforward_share': 1.0,
    'flight.touchdown_timing.motions': ['backflip'],
    'flight.touchdown_timing.decision_time_s': 0.1,
    'flight.touchdown_timing.window_s': 0.04,
    'flight.touchdown_timing.target_m': -0.075,
    'flight.touchdown_timing.gain_s_per_m': 0.6,
    'flight.touchdown_timing.max_advance_s': 0.05,
    'flight.touchdown_timing.advance_rate': 0.4,
    'flight.touchdown_timing.body_turn_share': 0.5,
    'flight.touchdown_timing.max_delay_s': 0.0,
    'flight.landing_hip_offset.motions': [''],
    'flight.landing_hip_offset.decision_time_s': 0.1,
    'flight.landing_hip_offset.window_s': 0.04,
    'flight.landing_hip_offset.target_m': -0.045,
    'flight.landing_hip_offset.gain_rad_per_m': 1.0,
    'flight.landing_hip_offset.max_offset_rad': 0.15,
    'flight.landing_hip_offset.offset_rate': 0.6,
    'landing_contact_hold_s': 0.03,
    'takeoff_release_s': 0.05,
    'stand.com_height': 0.0,
    'stand.com_height_rate': 0.05,
    'stand.posture_rate': 0.5,
    'stand.com_offset_x': 0.0,
}
for _phase in WBIC_PHASES:
    for _name, _value in _PHASE_DEFAULTS.items():
        DEFAULTS[f'{_phase}.{_name}'] = list(_value) if isinstance(_value, list) else _value
# The QP weights of config/wbic.yaml (see the why-comments there).
DEFAULTS.update({'stand.force_weight': 0.01, 'stand.floating_base_weight': [1000.0] * 6,
                 'takeoff.force_weight': 0.1, 'takeoff.floating_base_weight': [100.0] * 6,
                 'landing.force_weight': 1.0, 'landing.floating_base_weight': [10.0] * 6})
DEFAULTS['takeoff.tasks'] = ['com_position', 'body_orientation', 'joint_posture']
DEFAULTS['landing.tasks'] = ['foot_position', 'body_orientation', 'centroidal_momentum',
                             'com_position', 'joint_posture']


@dataclass
class PhaseGains:
    """Task list and gains of one WBIC phase."""

    tasks: tuple
    task_kp: dict
    task_kd: dict
    joint_kp: np.ndarray
    joint_kd: np.ndarray
    force_weight: float
    floating_base_weight: np.ndarray


@dataclass
class ControllerConfig:
    settings: WbicSettings
    phases: dict
    stale_state_s: float
    mpc_max_age_s: float
    mpc_grace_s: float
    max_delta_q: float
    torque_limit_share: float
    torque_limit_bus_voltage: float
    damping_kd: np.ndarray
    flight_kp: np.ndarray
    flight_kd: np.ndarray
    flight_foot_placement_hip_limit: float
    flight_max_hip_adduction: float
    flight_turn_sync_window_s: float
    flight_turn_sync_min_angle: float
    flight_feedforward_share: float
    touchdown_timing: TimingSettings
    landing_hip_offset: HipOffsetSettings
    landing_contact_hold_s: float
    takeoff_release_s: float
    stand_com_height: float
    stand_com_height_rate: float
    stand_posture_rate: float
    stand_com_offset_x: float


def _vector(params, name, size, minimum=0.0):
    value = np.asarray(params[name], dtype=float).ravel()
    if value.size == 1:
        value = np.full(size, float(value[0]))
    if value.shape != (size,):
        raise ValueError(f'{name}: need {size} values, got {value.size}')
    if not np.all(np.isfinite(value)) or np.any(value < minimum):
        raise ValueError(f'{name}: values must be finite and >= {minimum}, got {value}')
    return value


def _scalar(params, name, minimum=0.0, strict=False):
    value = float(params[name])
    ok = np.isfinite(value) and (value > minimum if strict else value >= minimum)
    if not ok:
        raise ValueError(f'{name}: must be {">" if strict else ">="} {minimum}, got {value}')
    return value


def _share(params, name):
    value = float(params[name])
    if not (np.isfinite(value) and 0.0 <= value <= 1.0):
        raise ValueError(f'{name}: must be in [0, 1] (0: no torque rows), got {value}')
    return value


def _prediction_window(params, prefix):
    """(motions, decision_time_s, window_s, target_m) of a flight decision's group."""
    motions = tuple(str(name) for name in params[prefix + 'motions'] if str(name))
    decision = _scalar(params, prefix + 'decision_time_s', 0.0, strict=True)
    window = _scalar(params, prefix + 'window_s')
    if window > decision:
        raise ValueError(f'{prefix}window_s: {window} is longer than decision_time_s '
                         f'{decision} (the window ends at the decision)')
    target = float(params[prefix + 'target_m'])
    if not np.isfinite(target):
        raise ValueError(f'{prefix}target_m: must be finite, got {target}')
    return motions, decision, window, target


def _touchdown_timing(params):
    prefix = 'flight.touchdown_timing.'
    motions, decision, window, target = _prediction_window(params, prefix)
    return TimingSettings(motions, decision, window, target,
                          _scalar(params, prefix + 'gain_s_per_m'),
                          _scalar(params, prefix + 'max_advance_s'),
                          _scalar(params, prefix + 'advance_rate', 0.0, strict=True),
                          _share(params, prefix + 'body_turn_share'),
                          _scalar(params, prefix + 'max_delay_s'))


def _landing_hip_offset(params):
    prefix = 'flight.landing_hip_offset.'
    return HipOffsetSettings(*_prediction_window(params, prefix),
                             _scalar(params, prefix + 'gain_rad_per_m'),
                             _scalar(params, prefix + 'max_offset_rad'),
                             _scalar(params, prefix + 'offset_rate', 0.0, strict=True))


def _phase(params, phase):
    tasks = tuple(params[f'{phase}.tasks'])
    for task in tasks:
        if task not in TASK_NAMES:
            raise ValueError(f'{phase}.tasks: unknown task {task!r}; tasks are {TASK_NAMES}')
    if len(set(tasks)) != len(tasks) or not tasks:
        raise ValueError(f'{phase}.tasks: must be a non-empty list without repeats')
    dims = {'body_orientation': 3, 'centroidal_momentum': 3, 'com_position': 3,
            'foot_position': 3, 'joint_posture': NUM_JOINTS}
    task_kp, task_kd = {}, {}
    for task, dim in dims.items():
        if task != 'centroidal_momentum':
            task_kp[task] = _vector(params, f'{phase}.{task}.kp', dim)
        task_kd[task] = _vector(params, f'{phase}.{task}.kd', dim)
    return PhaseGains(tasks, task_kp, task_kd,
                      _vector(params, f'{phase}.joint_kp', NUM_JOINTS),
                      _vector(params, f'{phase}.joint_kd', NUM_JOINTS),
                      _scalar(params, f'{phase}.force_weight', 0.0, strict=True),
                      _vector(params, f'{phase}.floating_base_weight', 6, minimum=1e-9))


def controller_config(params):
    """ControllerConfig from a flat {name: value} dict (missing names take DEFAULTS)."""
    merged = dict(DEFAULTS)
    unknown = set(params) - set(DEFAULTS)
    if unknown:
        raise ValueError(f'unknown WBIC parameters: {sorted(unknown)}')
    merged.update(params)
    settings = WbicSettings(pinv_eps_kinematic=_scalar(merged, 'pinv_eps_kinematic', 0, True),
                            pinv_eps_dynamic=_scalar(merged, 'pinv_eps_dynamic', 0, True),
                            mu=_scalar(merged, 'mu', 0, True),
                            fz_min=_scalar(merged, 'fz_min'),
                            fz_max=_scalar(merged, 'fz_max', 0, True))
    return ControllerConfig(
        settings=settings, phases={phase: _phase(merged, phase) for phase in WBIC_PHASES},
        stale_state_s=_scalar(merged, 'stale_state_s', 0, True),
        mpc_max_age_s=_scalar(merged, 'mpc_max_age_s', 0, True),
        mpc_grace_s=_scalar(merged, 'mpc_grace_s'),
        max_delta_q=_scalar(merged, 'max_delta_q', 0, True),
        torque_limit_share=_share(merged, 'torque_limit_share'),
        torque_limit_bus_voltage=_scalar(merged, 'torque_limit_bus_voltage', 0, True),
        damping_kd=_vector(merged, 'damping_kd', NUM_JOINTS),
        flight_kp=_vector(merged, 'flight.joint_kp', NUM_JOINTS),
        flight_kd=_vector(merged, 'flight.joint_kd', NUM_JOINTS),
        flight_foot_placement_hip_limit=_scalar(merged, 'flight.foot_placement_hip_limit'),
        flight_max_hip_adduction=_scalar(merged, 'flight.max_hip_adduction'),
        flight_turn_sync_window_s=_scalar(merged, 'flight.turn_sync_window_s'),
        flight_turn_sync_min_angle=_scalar(merged, 'flight.turn_sync_min_angle'),
        flight_feedforward_share=_share(merged, 'flight.feedforward_share'),
        touchdown_timing=_touchdown_timing(merged),
        landing_hip_offset=_landing_hip_offset(merged),
        landing_contact_hold_s=_scalar(merged, 'landing_contact_hold_s'),
        takeoff_release_s=_scalar(merged, 'takeoff_release_s'),
        stand_com_height=float(merged['stand.com_height']),
        stand_com_height_rate=_scalar(merged, 'stand.com_height_rate', 0, True),
        stand_posture_rate=_scalar(merged, 'stand.posture_rate', 0, True),
        stand_com_offset_x=float(merged['stand.com_offset_x']))


def flatten_ros_parameters(tree, node_name='wbic_node'):
    """Flat dotted {name: value} of a ROS parameter file's ``node: ros__parameters:`` tree."""
    params = tree[node_name]['ros__parameters']
    flat = {}

    def walk(prefix, value):
        if isinstance(value, dict):
            for key, sub in value.items():
                walk(f'{prefix}.{key}' if prefix else key, sub)
        else:
            flat[prefix] = value
    walk('', params)
    flat.pop('use_sim_time', None)
    return flat


def load_config_file(path, node_name='wbic_node'):
    """ControllerConfig from a ROS parameter file (for tests and the benchmark)."""
    import yaml
    with open(path) as stream:
        return controller_config(flatten_ros_parameters(yaml.safe_load(stream), node_name))
