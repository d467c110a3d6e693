"""Lumped-mass (single rigid body) model of the landing MPC: eq. (15)-(19) of the paper.

State (STATE_DIM = 12), world frame throughout:

    x = [Theta (roll, pitch, yaw; ZYX Euler), p (CoM), omega (angular velocity), p_dot]

Input: the forces of the NUM_CONTACTS point contacts on the robot, world frame, in the contact
order of ``humanoid_description.joints.CONTACT_NAMES``, as an array (NUM_CONTACTS, 3) or flat
(INPUT_DIM,).

Approximations of the paper (valid over one MPC horizon, re-linearised at every solve):

* Orientation kinematics, eq. (15): ``Theta_dot = E0 @ omega``. The paper writes ``R_0`` for
  ``E0``; Cheetah-Software (Di Carlo et al. 2018) uses the yaw-only ``Rz(yaw)^T``. Both are
  approximations of the exact ZYX map ``E0 = T(Theta_0)^-1`` for world-frame ``omega``
  (see ``rotation.world_rate_to_euler_rate``), which depends on pitch and yaw. We use the exact
  map at the current orientation: landing after a flip starts with pitch up to 0.8 rad or more,
  where the yaw-only map is off by 1/cos(pitch) ~ 1.4 in roll rate and misses the
  tan(pitch) coupling of the yaw rate, and ``R_0`` (a rotation, not an Euler-rate map) is not
  the right object at all. The state's ``omega`` is world-frame, so the map must take
  world-frame rates (the body-frame map would depend on roll and pitch instead).
* Inertia, eq. (16): ``I_G = R_0 I_B R_0^T`` with the full current orientation ``R_0``.
* Precession and nutation dropped: ``I omega_dot + omega x (I omega) ~ I omega_dot``.
* Moment arms ``c_i - p`` taken at the current CoM over the whole horizon (LTI model).

Discretisation (time step dt, forces held constant over a step): the continuous matrix A_c is
nilpotent (A_c^2 = 0: the ``omega -> Theta`` and ``p_dot -> p`` blocks feed rows that no block
reads), so ``A = exp(A_c dt) = I + A_c dt`` is exactly the A of eq. (19). For B and g two
options:

* ``'zoh'`` (default): the exact zero-order-hold discretisation
  ``B = (I dt + A_c dt^2 / 2) B_c`` (as Cheetah-Software's matrix exponential). A force acting
  over the step moves p by ``f dt^2 / (2 m)`` within that step.
* ``'euler'``: eq. (19) literally, ``B = B_c dt``; B has only the omega and p_dot rows, so a
  force moves p and Theta only one step later. At dt = 0.1 s this lag is large
  (0.05 m of CoM travel per step at a 10 m/s^2 deceleration).
"""

import numpy as np
from humanoid_description.joints import NUM_CONTACTS
from humanoid_description.model import GRAVITY

from humanoid_mpc.rotation import (
    SPATIAL_DIM,
    euler_zyx_to_rotation,
    rotation_exp,
    rotation_to_euler_zyx,
    skew,
    world_rate_to_euler_rate,
)

FORCE_DIM = SPATIAL_DIM
STATE_DIM = 4 * SPATIAL_DIM
INPUT_DIM = NUM_CONTACTS * FORCE_DIM
ORIENTATION = slice(0, SPATIAL_DIM)
POSITION = slice(SPATIAL_DIM, 2 * SPATIAL_DIM)
ANGULAR_VELOCITY = slice(2 * SPATIAL_DIM, 3 * SPATIAL_DIM)
LINEAR_VELOCITY = slice(3 * SPATIAL_DIM, 4 * SPATIAL_DIM)

STANDARD_GRAVITY = GRAVITY
DISCRETISATIONS = ('zoh', 'euler')
DEFAULT_SUBSTEPS = 50


def as_state(x, name='state'):
    """``x`` as a finite float vector (STATE_DIM,); ValueError otherwise."""
    state = np.asarray(x, dtype=float)
    if state.shape != (STATE_DIM,):
        raise ValueError(f'{name} must have shape ({STATE_DIM},), not {state.shape}')
    if not np.all(np.isfinite(state)):
        raise ValueError(f'{name} contains NaN or inf: {state}')
    return state


def as_contacts(contacts, name='contacts'):
    """Contact positions as a finite (NUM_CONTACTS, 3) array; ValueError otherwise."""
    points = np.asarray(contacts, dtype=float)
    if points.shape != (NUM_CONTACTS, SPATIAL_DIM):
        raise ValueError(f'{name} must have shape ({NUM_CONTACTS}, {SPATIAL_DIM}) in the '
                         f'contact order, not {points.shape}')
    if not np.all(np.isfinite(points)):
        raise ValueError(f'{name} contains NaN or inf: {points}')
    return points


def as_forces(forces, name='forces'):
    """Contact forces as a finite (NUM_CONTACTS, 3) array from (NUM_CONTACTS, 3) or flat."""
    values = np.asarray(forces, dtype=float)
    if values.shape == (INPUT_DIM,):
        values = values.reshape(NUM_CONTACTS, FORCE_DIM)
    if values.shape != (NUM_CONTACTS, FORCE_DIM):
        raise ValueError(f'{name} must have shape ({NUM_CONTACTS}, {FORCE_DIM}) or '
                         f'({INPUT_DIM},), not {values.shape}')
    if not np.all(np.isfinite(values)):
        raise ValueError(f'{name} contains NaN or inf: {values}')
    return values


def _as_positive_scalar(value, name):
    scalar = float(value)
    if not np.isfinite(scalar) or scalar <= 0.0:
        raise ValueError(f'{name} must be a finite positive number, not {value!r}')
    return scalar


class LumpedMassModel:
    """The single rigid body of the landing MPC: mass, body-frame inertia, gravity."""

    def __init__(self, mass, body_inertia, gravity=STANDARD_GRAVITY, discretisation='zoh'):
        """Validate and store the model.

        mass: kg, finite and positive. body_inertia: kg m^2 about the CoM in the body frame,
        a (3, 3) symmetric positive-definite matrix or its diagonal (3,). gravity: m/s^2,
        magnitude along -z. discretisation: one of DISCRETISATIONS (see module docstring).
        """
        self._mass = _as_positive_scalar(mass, 'mass')
        inertia = np.asarray(body_inertia, dtype=float)
        if inertia.shape == (SPATIAL_DIM,):
            inertia = np.diag(inertia)
        if inertia.shape != (SPATIAL_DIM, SPATIAL_DIM) or not np.all(np.isfinite(inertia)):
            raise ValueError('body_inertia must be a finite (3, 3) matrix or diagonal (3,), '
                             f'got {np.asarray(body_inertia)!r}')
        if not np.allclose(inertia, inertia.T, rtol=0.0, atol=1e-9 * np.abs(inertia).max()):
            raise ValueError(f'body_inertia must be symmetric, got {inertia}')
        eigenvalues = np.linalg.eigvalsh(inertia)
        if eigenvalues.min() <= 0.0:
            raise ValueError(f'body_inertia must be positive definite, eigenvalues {eigenvalues}')
        # The triangle inequality of principal moments holds for every physical body.
        if 2.0 * eigenvalues.max() > eigenvalues.sum() * (1.0 + 1e-9):
            raise ValueError(f'body_inertia violates the triangle inequality, {eigenvalues}')
        self._body_inertia = inertia
        self._body_inertia_inv = np.linalg.inv(inertia)
        gravity = _as_positive_scalar(gravity, 'gravity')
        self._gravity_vector = np.array([0.0, 0.0, -gravity])
        if discretisation not in DISCRETISATIONS:
            raise ValueError(f'discretisation must be one of {DISCRETISATIONS}, '
                             f'not {discretisation!r}')
        self._discretisation = discretisation

    @property
    def mass(self):
        """Total mass, kg."""
        return self._mass

    @property
    def body_inertia(self):
        """Body-frame inertia about the CoM, kg m^2 (a copy)."""
        return self._body_inertia.copy()

    @property
    def gravity_vector(self):
        """Gravitational acceleration in the world frame, m/s^2 (a copy)."""
        return self._gravity_vector.copy()

    @property
    def discretisation(self):
        """'zoh' or 'euler' (see the module docstring)."""
        return self._discretisation

    def world_inertia(self, euler):
        """Eq. (16): the inertia in world axes at orientation ``euler``, ``R I_B R^T``."""
        rotation = euler_zyx_to_rotation(euler)
        return rotation @ self._body_inertia @ rotation.T

    def continuous_dynamics(self, theta0, com, contacts):
        """Continuous LTI model ``x_dot = A_c x + B_c f + g_c`` linearised at (theta0, com).

        Returns (A_c (12, 12), B_c (12, INPUT_DIM), g_c (12,)).
        """
        theta0 = np.asarray(theta0, dtype=float)
        com = np.asarray(com, dtype=float)
        contacts = as_contacts(contacts)
        euler_rate_map = world_rate_to_euler_rate(theta0)  # validates theta0
        if com.shape != (SPATIAL_DIM,) or not np.all(np.isfinite(com)):
            raise ValueError(f'com must be a finite vector (3,), got {com!r}')
        a_cont = np.zeros((STATE_DIM, STATE_DIM))
        a_cont[ORIENTATION, ANGULAR_VELOCITY] = euler_rate_map
        a_cont[POSITION, LINEAR_VELOCITY] = np.eye(SPATIAL_DIM)
        world_inertia_inv = np.linalg.inv(self.world_inertia(theta0))
        arms = contacts - com
        b_cont = np.zeros((STATE_DIM, INPUT_DIM))
        # omega rows: I_G^-1 [c_i - p]x for every contact side by side.
        b_cont[ANGULAR_VELOCITY] = world_inertia_inv @ np.hstack([skew(arm) for arm in arms])
        b_cont[LINEAR_VELOCITY] = np.tile(np.eye(SPATIAL_DIM) / self._mass, NUM_CONTACTS)
        g_cont = np.zeros(STATE_DIM)
        g_cont[LINEAR_VELOCITY] = self._gravity_vector
        return a_cont, b_cont, g_cont

    def discrete_dynamics(self, theta0, com, contacts, dt):
        """Eq. (17)-(19): ``x(k+1) = A x(k) + B f(k) + g_hat`` for a step ``dt`` (s).

        Linearised at orientation ``theta0`` (roll, pitch, yaw) and CoM ``com`` with the contact
        points ``contacts`` (NUM_CONTACTS, 3), all world frame. Returns (A, B, g_hat).
        """
        dt = _as_positive_scalar(dt, 'dt')
        a_cont, b_cont, g_cont = self.continuous_dynamics(theta0, com, contacts)
        a_disc = np.eye(STATE_DIM) + a_cont * dt  # exact: a_cont is nilpotent of order 2
        if self._discretisation == 'zoh':
            # integral_0^dt exp(A_c s) ds = I dt + A_c dt^2 / 2, again exact since A_c^2 = 0.
            hold = np.eye(STATE_DIM) * dt + a_cont * (0.5 * dt * dt)
        else:
            hold = np.eye(STATE_DIM) * dt
        return a_disc, hold @ b_cont, hold @ g_cont

    def step(self, x, f, contacts, dt):
        """One step of the linear model, linearised at the state ``x`` itself."""
        state = as_state(x)
        forces = as_forces(f)
        a_disc, b_disc, g_hat = self.discrete_dynamics(
            state[ORIENTATION], state[POSITION], contacts, dt)
        return a_disc @ state + b_disc @ forces.reshape(INPUT_DIM) + g_hat

    def simulate_rigid_body(self, x, f, contacts, dt, substeps=DEFAULT_SUBSTEPS):
        """Integrate the full nonlinear single rigid body over ``dt`` with forces held constant.

        Unlike the MPC model this keeps the gyroscopic term ``omega x (I omega)``, the rotating
        inertia, the exact rotation update on SO(3) and the moment arms ``c_i - p`` changing
        as the CoM moves; it is the plant of the closed-loop tests. The contact points stay
        fixed (feet planted). Translation is integrated exactly (constant force); rotation with
        the explicit midpoint rule on ``substeps`` substeps. Returns the next state (12,), its
        roll and yaw kept continuous with those of ``x``.
        """
        state = as_state(x)
        forces = as_forces(f)
        contacts = as_contacts(contacts)
        dt = _as_positive_scalar(dt, 'dt')
        if int(substeps) != substeps or substeps < 1:
            raise ValueError(f'substeps must be a positive integer, not {substeps!r}')
        step = dt / int(substeps)
        rotation = euler_zyx_to_rotation(state[ORIENTATION])
        position = state[POSITION].copy()
        velocity = state[LINEAR_VELOCITY].copy()
        body_rate = rotation.T @ state[ANGULAR_VELOCITY]
        acceleration = forces.sum(axis=0) / self._mass + self._gravity_vector
        for _ in range(int(substeps)):
            mid_position = position + 0.5 * step * velocity + 0.125 * step**2 * acceleration
            rate_dot = self._body_rate_derivative(rotation, body_rate, mid_position, forces,
                                                  contacts)
            mid_rate = body_rate + 0.5 * step * rate_dot
            mid_rotation = rotation @ rotation_exp(0.5 * step * body_rate)
            rate_dot_mid = self._body_rate_derivative(mid_rotation, mid_rate, mid_position,
                                                      forces, contacts)
            rotation = rotation @ rotation_exp(step * mid_rate)
            body_rate = body_rate + step * rate_dot_mid
            position = position + step * velocity + 0.5 * step**2 * acceleration
            velocity = velocity + step * acceleration
        next_state = np.empty(STATE_DIM)
        next_state[ORIENTATION] = rotation_to_euler_zyx(rotation, near=state[ORIENTATION])
        next_state[POSITION] = position
        next_state[ANGULAR_VELOCITY] = rotation @ body_rate
        next_state[LINEAR_VELOCITY] = velocity
        return next_state

    def _body_rate_derivative(self, rotation, body_rate, position, forces, contacts):
        """Euler's equation in the body frame: I w_dot = R^T tau - w x (I w)."""
        torque_world = np.cross(contacts - position, forces).sum(axis=0)
        gyroscopic = np.cross(body_rate, self._body_inertia @ body_rate)
        return self._body_inertia_inv @ (rotation.T @ torque_world - gyroscopic)
