"""Parameters of the landing MPC, read from a ROS parameter file (config/mpc.yaml).

The YAML file is the one source of the values, the robot description of the lumped mass
(robot_lumped_mass); ``MpcConfig`` has no defaults so that a missing parameter is an error,
not a silent second copy of a number.
"""

import dataclasses
import math
from pathlib import Path

import yaml

from humanoid_mpc.lumped_mass import DISCRETISATIONS, STATE_DIM

NODE_NAME = 'mpc_node'
ROS_PARAMETERS_KEY = 'ros__parameters'
INERTIA_DIAGONAL_LEN = 3
INERTIA_FULL_LEN = 6  # ixx, iyy, izz, ixy, ixz, iyz
# Parameters of mpc_node itself (same section of the file), not of the MPC.
NODE_ONLY_PARAMETERS = ('active_in_stand', 'full_contact_landing', 'stale_state_s',
                        'use_sim_time')
# Fields of MpcConfig that are the robot's, not the node's parameters (robot_lumped_mass).
ROBOT_FIELDS = ('mass', 'body_inertia', 'gravity')
# The file's section of a round-number body for the library's tests (not the node's).
LIBRARY_TEST_BODY_KEY = 'library_test_body'


def robot_lumped_mass(pose='stand'):
    """{mass, body_inertia, gravity} of the robot as one body: the URDF's total mass, its
    composite inertia about the CoM in the base frame at a named pose ([ixx, iyy, izz, ixy,
    ixz, iyz]) and the project's gravity."""
    import numpy as np
    import pinocchio as pin

    from humanoid_description.model import GRAVITY, load_pinocchio_model
    from humanoid_description.poses import pose_joint_positions
    model = load_pinocchio_model()
    data = model.createData()
    q = pin.neutral(model)
    q[7:] = pose_joint_positions(pose)
    pin.ccrba(model, data, q, np.zeros(model.nv))
    inertia = data.Ig.inertia
    return {'mass': float(data.Ig.mass),
            'body_inertia': (inertia[0, 0], inertia[1, 1], inertia[2, 2], inertia[0, 1],
                             inertia[0, 2], inertia[1, 2]),
            'gravity': GRAVITY}


@dataclasses.dataclass(frozen=True)
class MpcConfig:
    """Validated parameters of the landing MPC (units: s, Hz, N, m, kg, rad)."""

    dt: float
    horizon: int
    rate_hz: float
    impact_resolve_s: float
    mu: float
    f_z_min: float
    f_z_max: float
    q_diag: tuple
    r_weight: float
    height_offset: float
    pitch_limit: float
    mass: float
    body_inertia: tuple
    gravity: float
    discretisation: str
    osqp_eps_abs: float
    osqp_eps_rel: float
    osqp_max_iter: int
    osqp_polishing: bool
    osqp_time_limit_s: float

    def __post_init__(self):
        """Check every field; ValueError naming the parameter on the first bad one."""
        _require(isinstance(self.horizon, int) and not isinstance(self.horizon, bool)
                 and self.horizon >= 1, 'horizon', self.horizon, 'an integer >= 1')
        _require(isinstance(self.osqp_max_iter, int) and self.osqp_max_iter >= 1,
                 'osqp_max_iter', self.osqp_max_iter, 'an integer >= 1')
        _require(isinstance(self.osqp_polishing, bool), 'osqp_polishing', self.osqp_polishing,
                 'a boolean')
        for name in ('dt', 'rate_hz', 'mu', 'f_z_max', 'r_weight', 'mass', 'gravity',
                     'osqp_eps_abs'):
            _require_finite(self, name, lower_exclusive=0.0)
        for name in ('f_z_min', 'height_offset', 'osqp_eps_rel', 'osqp_time_limit_s',
                     'impact_resolve_s'):
            _require_finite(self, name, lower_inclusive=0.0)
        _require_finite(self, 'pitch_limit', lower_exclusive=0.0)
        _require(self.pitch_limit < math.pi / 2, 'pitch_limit', self.pitch_limit, '< pi/2')
        _require(self.f_z_min <= self.f_z_max, 'f_z_min', self.f_z_min,
                 f'<= f_z_max = {self.f_z_max}')
        q_diag = tuple(float(value) for value in self.q_diag)
        _require(len(q_diag) == STATE_DIM and all(math.isfinite(v) and v >= 0 for v in q_diag),
                 'q_diag', self.q_diag, f'{STATE_DIM} finite non-negative numbers')
        object.__setattr__(self, 'q_diag', q_diag)
        inertia = tuple(float(value) for value in self.body_inertia)
        _require(len(inertia) in (INERTIA_DIAGONAL_LEN, INERTIA_FULL_LEN)
                 and all(math.isfinite(v) for v in inertia), 'body_inertia', self.body_inertia,
                 '[ixx, iyy, izz] or [ixx, iyy, izz, ixy, ixz, iyz], finite')
        object.__setattr__(self, 'body_inertia', inertia)
        _require(self.discretisation in DISCRETISATIONS, 'discretisation', self.discretisation,
                 f'one of {DISCRETISATIONS}')

    def body_inertia_matrix(self):
        """The body inertia as a symmetric (3, 3) list of lists."""
        if len(self.body_inertia) == INERTIA_DIAGONAL_LEN:
            ixx, iyy, izz = self.body_inertia
            ixy = ixz = iyz = 0.0
        else:
            ixx, iyy, izz, ixy, ixz, iyz = self.body_inertia
        return [[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]]

    @classmethod
    def from_parameters(cls, parameters):
        """Build from a mapping of parameter names; unknown or missing names are errors."""
        names = {field.name for field in dataclasses.fields(cls)}
        unknown = sorted(set(parameters) - names)
        missing = sorted(names - set(parameters))
        if unknown or missing:
            raise ValueError(f'MPC parameters: unknown {unknown}, missing {missing}')
        values = dict(parameters)
        # ROS parameter files write 10 for 10.0; accept integers where a float is meant.
        for field in dataclasses.fields(cls):
            if field.type is float and isinstance(values[field.name], int) \
                    and not isinstance(values[field.name], bool):
                values[field.name] = float(values[field.name])
        return cls(**values)


def load_mpc_config(path, node_name=NODE_NAME, node_only=NODE_ONLY_PARAMETERS):
    """Read ``node_name: ros__parameters: {...}`` of a ROS parameter file into MpcConfig.

    node_only: names of the node's own parameters in the same section, skipped here. The
    lumped body (mass, body_inertia) is the file's library_test_body when it has one, else the
    robot's (robot_lumped_mass); gravity is the project's.
    """
    with Path(path).open(encoding='utf-8') as stream:
        document = yaml.safe_load(stream)
    try:
        parameters = document[node_name][ROS_PARAMETERS_KEY]
    except (KeyError, TypeError):
        raise ValueError(f'{path}: no {node_name}/{ROS_PARAMETERS_KEY} section') from None
    body = (document.get(LIBRARY_TEST_BODY_KEY) or {}).get(ROS_PARAMETERS_KEY)
    if body is None:
        body = robot_lumped_mass()
    from humanoid_description.model import GRAVITY
    return MpcConfig.from_parameters({**{k: v for k, v in parameters.items()
                                         if k not in node_only},
                                      'mass': body['mass'], 'body_inertia': body['body_inertia'],
                                      'gravity': GRAVITY})


def _require(condition, name, value, expected):
    if not condition:
        raise ValueError(f'MPC parameter {name} must be {expected}, not {value!r}')


def _require_finite(config, name, lower_exclusive=None, lower_inclusive=None):
    value = getattr(config, name)
    ok = isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)
    if ok and lower_exclusive is not None:
        ok = value > lower_exclusive
    if ok and lower_inclusive is not None:
        ok = value >= lower_inclusive
    bound = f'> {lower_exclusive}' if lower_exclusive is not None else f'>= {lower_inclusive}'
    _require(ok, name, value, f'a finite number {bound}')
