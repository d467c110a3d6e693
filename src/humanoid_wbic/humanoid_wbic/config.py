"""WBIC controller parameters: flat ROS-parameter dictionary <-> checked dataclasses.

The ROS parameter file config/wbic.yaml (``wbic_node: ros__parameters:``) nests per-phase
groups; ROS flattens them to dotted names ('stand.tasks', 'landing.com_position.kp'). ``DEFAULTS``
is that file's values (the one source); ``parameter_specs()`` gives each parameter's
description and range for the node's declaration; ``controller_config(params)`` checks a flat
dict over DEFAULTS and returns a ``ControllerConfig`` (ValueError with the parameter's name on
a bad value).
"""
from dataclasses import dataclass

import numpy as np

from humanoid_description.joints import NUM_JOINTS
from humanoid_description.parameters import Spec, yaml_parameters
from humanoid_wbic.touchdown_timing import HipOffsetSettings, TimingSettings
from humanoid_wbic.wbic import WbicSettings

TASK_NAMES = ('body_orientation', 'centroidal_momentum', 'com_position', 'foot_position',
              'joint_posture')
WBIC_PHASES = ('stand', 'takeoff', 'landing')

# config/wbic.yaml is the one source of every value: DEFAULTS is its wbic_node section (without
# the node's own actuator_config), so a controller_config({...}) of a few names is the tuned
# controller with those changed.
NODE_ONLY_PARAMETERS = ('actuator_config', 'phase_manager_timeout_s')
DEFAULTS = {name: value for name, value in
            yaml_parameters('wbic.yaml', 'wbic_node').items()
            if name not in NODE_ONLY_PARAMETERS}
TASK_DIMS = {'body_orientation': 3, 'centroidal_momentum': 3, 'com_position': 3,
             'foot_position': 3, 'joint_posture': NUM_JOINTS}

# Bounds of the gains, well inside the stability of the 2 ms control tick (kp dt^2 << 1):
# task kp <= 1e4 1/s^2 (100 rad/s, a fifth of the tick's 1571 rad/s Nyquist), kd <= 1e3 1/s;
# joint kp <= 1000 N m/rad and kd <= 50 N m s/rad (5x the stiffest PD the project uses, the
# 300 / 6 of pd_stand.yaml, and its flight 60 / 2).
TASK_KP_MAX, TASK_KD_MAX, JOINT_KP_MAX, JOINT_KD_MAX = 1.0e4, 1.0e3, 1000.0, 50.0
QP_WEIGHT_MAX = 1.0e6


def _phase_specs(phase):
    specs = {f'{phase}.tasks': Spec(f'{phase}: task list, highest priority first',
                                    choices=TASK_NAMES, min_length=1, kind='str[]'),
             f'{phase}.joint_kp': Spec(f'{phase}: joint PD stiffness sent with q_des, N m/rad',
                                       0.0, JOINT_KP_MAX, length=NUM_JOINTS),
             f'{phase}.joint_kd': Spec(f'{phase}: joint PD damping, N m s/rad', 0.0,
                                       JOINT_KD_MAX, length=NUM_JOINTS),
             f'{phase}.force_weight': Spec(f'{phase}: QP weight Q1 on the contact forces\' '
                                           'change, per N^2', 0.0, QP_WEIGHT_MAX,
                                           open_low=True),
             f'{phase}.floating_base_weight': Spec(f'{phase}: QP weights Q2 on the floating '
                                                   'base acceleration change', 1e-9,
                                                   QP_WEIGHT_MAX, length=6)}
    for task, dim in TASK_DIMS.items():
        if task != 'centroidal_momentum':
            specs[f'{phase}.{task}.kp'] = Spec(f'{phase}: {task} task stiffness, 1/s^2', 0.0,
                                               TASK_KP_MAX, length=dim)
        specs[f'{phase}.{task}.kd'] = Spec(f'{phase}: {task} task damping, 1/s', 0.0,
                                           TASK_KD_MAX, length=dim)
    return specs


def _decision_specs(group, gain, gain_unit, limit, limit_text, rate_text):
    prefix = f'flight.{group}.'
    return {prefix + 'decision_time_s': Spec(f'{group}: s after lift-off of the decision', 0.0,
                                             1.0, open_low=True),
            prefix + 'window_s': Spec(f'{group}: s of prediction averaged before it', 0.0, 1.0),
            prefix + 'target_m': Spec(f'{group}: target capture point along the turn, m',
                                      -1.0, 1.0),
            prefix + gain: Spec(f'{group}: gain, {gain_unit}', 0.0, 10.0),
            prefix + limit: Spec(f'{group}: {limit_text}', 0.0, 0.5),
            prefix + rate_text[0]: Spec(f'{group}: {rate_text[1]}', 0.0, 10.0, open_low=True)}


def parameter_specs():
    """The Spec of every wbic_node parameter (config/wbic.yaml holds the values)."""
    joint = NUM_JOINTS
    specs = {
        'actuator_config': Spec("actuator model file ('' = config/actuators.yaml)",
                                read_only=True),
        'phase_manager_timeout_s': Spec('sim s without the phase manager\'s heartbeat before '
                                        'a motion is damped', 0.0, 10.0, open_low=True),
        'pinv_eps_kinematic': Spec('damping of the kinematic pseudo-inverses', 0.0, 1.0,
                                   open_low=True),
        'pinv_eps_dynamic': Spec('damping of the dynamically consistent pseudo-inverses', 0.0,
                                 1.0, open_low=True),
        # mu <= 2: above any rubber-on-floor friction (the sim's surfaces are 0.6-1.0).
        'mu': Spec('friction pyramid coefficient of the QP', 0.0, 2.0, open_low=True),
        'fz_min': Spec('least normal force per contact point, N', 0.0, 1000.0),
        'fz_max': Spec('largest normal force per contact point, N', 0.0, 5000.0,
                       open_low=True),
        'stale_state_s': Spec('a state older than this (s of sim time) is stale: damping', 0.0,
                              1.0, open_low=True),
        'mpc_max_age_s': Spec('s an MPC solution is used in landing', 0.0, 5.0, open_low=True),
        'mpc_grace_s': Spec('s of landing without an MPC solution before damping', 0.0, 5.0),
        'landing_contact_hold_s': Spec('s a landed contact stays in the QP after its sensor '
                                       'opens', 0.0, 1.0),
        'takeoff_release_s': Spec('s before the planned lift-off that open sensors release '
                                  'their contact', 0.0, 1.0),
        # pi: a joint offset beyond half a turn is no correction.
        'max_delta_q': Spec('largest joint offset of q_des, rad', 0.0, 3.1416, open_low=True),
        'torque_limit_share': Spec('share of the actuator torque interval the QP may use '
                                   '(0: no torque rows)', 0.0, 1.0),
        'torque_relaxation_weight': Spec('weight per (N m)^2 of the joint accelerations given '
                                         'up to meet the torque rows (0: the rows are dropped '
                                         'instead)', 0.0, 1e9),
        # 60 V: the full battery (actuators.yaml); the bus never exceeds it.
        'torque_limit_bus_voltage': Spec('bus voltage of the torque rows without a fresh '
                                         'reading, V', 0.0, 60.0, open_low=True),
        'damping_kd': Spec('joint damping of the safe mode, N m s/rad', 0.0, JOINT_KD_MAX,
                           length=joint),
        'flight.joint_kp': Spec('flight joint PD stiffness, N m/rad', 0.0, JOINT_KP_MAX,
                                length=joint),
        'flight.joint_kd': Spec('flight joint PD damping, N m s/rad', 0.0, JOINT_KD_MAX,
                                length=joint),
        'flight.foot_placement_hip_limit': Spec('largest hip change of the foot placement, '
                                                'rad', 0.0, 1.6),
        # 0.6 rad: the planner's range of its own max_flight_hip_adduction.
        'flight.max_hip_adduction': Spec('most hip adduction in flight, rad', 0.0, 0.6),
        'flight.turn_sync_window_s': Spec('s the legs may follow the plan off the clock in a '
                                          'turn (0: off)', 0.0, 1.0),
        'flight.feedforward_share': Spec('share of the plan\'s inverse dynamics sent as tau_ff '
                                         'in flight', 0.0, 1.0),
        'stand.com_height': Spec('CoM height offset from the nominal stand, m (a crouch is '
                                 'negative; +0.05: the legs near straight)', -0.15, 0.05),
        'stand.com_height_rate': Spec('rate of the CoM height reference, m/s', 0.0, 0.5,
                                      open_low=True),
        'stand.posture_rate': Spec('rate of the stand posture reference, rad/s', 0.0, 5.0,
                                   open_low=True),
        'stand.yaw_rate': Spec('rate of the stand heading reference toward the feet\'s, rad/s',
                               0.0, 1.0),
        # +-0.05 m: the foot is 0.14 m long, so the CoM stays 2 cm inside its edges.
        'stand.com_offset_x': Spec('CoM target forward of the feet\' centre, m', -0.05, 0.05),
    }
    specs.update(_decision_specs('touchdown_timing', 'gain_s_per_m', 's of plan time per m',
                                 'max_advance_s', 'largest advance, s',
                                 ('advance_rate', 'rate of the advance, s/s')))
    specs['flight.touchdown_timing.body_turn_share'] = Spec(
        'touchdown_timing: share of the body\'s turn in the prediction', 0.0, 1.0)
    specs['flight.touchdown_timing.max_delay_s'] = Spec('touchdown_timing: largest delay, s',
                                                        0.0, 0.5)
    specs.update(_decision_specs('landing_hip_offset', 'gain_rad_per_m', 'rad per m',
                                 'max_offset_rad', 'largest hip pitch offset, rad',
                                 ('offset_rate', 'rate of the offset, rad/s')))
    for phase in WBIC_PHASES:
        specs.update(_phase_specs(phase))
    return specs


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
    torque_relaxation_weight: float | None   # None: the torque rows are dropped when unmet
    torque_limit_bus_voltage: float
    damping_kd: np.ndarray
    flight_kp: np.ndarray
    flight_kd: np.ndarray
    flight_foot_placement_hip_limit: float
    flight_max_hip_adduction: float
    flight_turn_sync_window_s: float
    flight_feedforward_share: float
    touchdown_timing: TimingSettings
    landing_hip_offset: HipOffsetSettings
    landing_contact_hold_s: float
    takeoff_release_s: float
    stand_com_height: float
    stand_com_height_rate: float
    stand_posture_rate: float
    stand_yaw_rate: float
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


def _finite(params, name):
    value = float(params[name])
    if not np.isfinite(value):
        raise ValueError(f'{name}: must be finite, got {value}')
    return value


def _share(params, name):
    value = float(params[name])
    if not (np.isfinite(value) and 0.0 <= value <= 1.0):
        raise ValueError(f'{name}: must be in [0, 1] (0: no torque rows), got {value}')
    return value


def _prediction_window(params, prefix):
    """(decision_time_s, window_s, target_m) of a flight decision's group."""
    decision = _scalar(params, prefix + 'decision_time_s', 0.0, strict=True)
    window = _scalar(params, prefix + 'window_s')
    if window > decision:
        raise ValueError(f'{prefix}window_s: {window} is longer than decision_time_s '
                         f'{decision} (the window ends at the decision)')
    target = float(params[prefix + 'target_m'])
    if not np.isfinite(target):
        raise ValueError(f'{prefix}target_m: must be finite, got {target}')
    return decision, window, target


def _touchdown_timing(params):
    prefix = 'flight.touchdown_timing.'
    decision, window, target = _prediction_window(params, prefix)
    return TimingSettings(decision, window, target,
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
    task_kp, task_kd = {}, {}
    for task, dim in TASK_DIMS.items():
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
        torque_relaxation_weight=(_scalar(merged, 'torque_relaxation_weight') or None),
        torque_limit_bus_voltage=_scalar(merged, 'torque_limit_bus_voltage', 0, True),
        damping_kd=_vector(merged, 'damping_kd', NUM_JOINTS),
        flight_kp=_vector(merged, 'flight.joint_kp', NUM_JOINTS),
        flight_kd=_vector(merged, 'flight.joint_kd', NUM_JOINTS),
        flight_foot_placement_hip_limit=_scalar(merged, 'flight.foot_placement_hip_limit'),
        flight_max_hip_adduction=_scalar(merged, 'flight.max_hip_adduction'),
        flight_turn_sync_window_s=_scalar(merged, 'flight.turn_sync_window_s'),
        flight_feedforward_share=_share(merged, 'flight.feedforward_share'),
        touchdown_timing=_touchdown_timing(merged),
        landing_hip_offset=_landing_hip_offset(merged),
        landing_contact_hold_s=_scalar(merged, 'landing_contact_hold_s'),
        takeoff_release_s=_scalar(merged, 'takeoff_release_s'),
        stand_com_height=_finite(merged, 'stand.com_height'),
        stand_com_height_rate=_scalar(merged, 'stand.com_height_rate', 0, True),
        stand_posture_rate=_scalar(merged, 'stand.posture_rate', 0, True),
        stand_yaw_rate=_scalar(merged, 'stand.yaw_rate', 0, False),
        stand_com_offset_x=_finite(merged, 'stand.com_offset_x'))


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
    for name in NODE_ONLY_PARAMETERS:
        flat.pop(name, None)
    return flat


def load_config_file(path, node_name='wbic_node'):
    """ControllerConfig from a ROS parameter file (for tests and the benchmark)."""
    import yaml
    with open(path) as stream:
        return controller_config(flatten_ros_parameters(yaml.safe_load(stream), node_name))
