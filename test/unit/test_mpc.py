"""Unit tests of the landing MPC library (humanoid_mpc): model, reference, QP, faults, closed loop.

Run from the repository root with
    PYTHONPATH=src/humanoid_mpc:src/humanoid_description \
        .venv/bin/python -m pytest test/unit/test_mpc.py

The closed-loop tests step the nonlinear single rigid body (gyroscopic term, exact rotation,
moving moment arms) with the MPC re-solved at a fixed rate and its first force held in between
(zero-order hold). At the paper's 10 Hz with 0.1 s holds the MPC alone settles landings of 4 m/s
down with +-3 rad/s pitch and +-4 rad/s yaw, and +-6 rad/s pitch up to 2 m/s down. The corners,
4 m/s with +-6 rad/s pitch (and 4 m/s with 4 rad/s, 3 m/s with 6 rad/s), it settles when
re-solved at 20 or 30 Hz (same dt 0.1 s and horizon 15; 30 Hz is the configured rate):
test_closed_loop_corners_at_higher_rates. At 10 Hz
the MPC alone does not stabilise those: over one 0.1 s hold the body turns 0.4-0.6 rad and
drops 0.18 m, far from the linearisation, and the CoM is pushed out over the toes. On the robot
the 500 Hz WBIC tracks the MPC's plan in between (Section III-C); to be revisited with it.
"""

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest
import qpsolvers
import scipy.linalg
import scipy.sparse as sparse
from humanoid_description.joints import CONTACT_NAMES, NUM_CONTACTS
from humanoid_mpc.config import MpcConfig, load_mpc_config
from humanoid_mpc.landing_qp import LandingMpc, MpcSolution, NoContactError
from humanoid_mpc.lumped_mass import (
    ANGULAR_VELOCITY,
    FORCE_DIM,
    INPUT_DIM,
    LINEAR_VELOCITY,
    ORIENTATION,
    POSITION,
    STATE_DIM,
    LumpedMassModel,
)
from humanoid_mpc.reference import LandingReference, contact_centre
from humanoid_mpc.rotation import (
    PITCH,
    ROLL,
    YAW,
    euler_zyx_to_rotation,
    rotation_angle_between,
    rotation_exp,
    rotation_to_euler_zyx,
    rotation_z,
    world_rate_to_euler_rate,
)

REPO_ROOT = Path(__file__).resolve().parents[2]
CONFIG_PATH = REPO_ROOT / 'config' / 'mpc.yaml'
# The paper's MPC update rate (Section III-B); config/mpc.yaml runs it at 30 Hz.
PAPER_RATE_HZ = 10.0

# Test geometry from the robot description: feet 0.2 m apart, toe +0.085 m and heel -0.05 m
# from the ankle in x, on the ground; CoM 0.55 m up over the centre of the four points.
FOOT_HALF_SEPARATION = 0.1
TOE_X, HEEL_X = 0.085, -0.05
TOUCHDOWN_COM_HEIGHT = 0.55
CONTACT_POSITIONS = {
    'left_toe': (TOE_X, FOOT_HALF_SEPARATION, 0.0),
    'left_heel': (HEEL_X, FOOT_HALF_SEPARATION, 0.0),
    'right_toe': (TOE_X, -FOOT_HALF_SEPARATION, 0.0),
    'right_heel': (HEEL_X, -FOOT_HALF_SEPARATION, 0.0),
}
CONTACTS = np.array([CONTACT_POSITIONS[name] for name in CONTACT_NAMES])
ALL_IN_CONTACT = np.ones(NUM_CONTACTS, dtype=bool)

# Closed loop: the MPC must bring the body to rest at the reference within 1.5 s and stay there
# (checked at every step from 1.5 s to 2.0 s).
SETTLE_TIME_S = 1.5
END_TIME_S = 2.0
TOLERANCE_LINEAR_SPEED = 0.1      # m/s, |p_dot|
TOLERANCE_ANGULAR_SPEED = 0.2     # rad/s, |omega|
TOLERANCE_POSITION = 0.03         # m, |p - p_ref|
TOLERANCE_ANGLE = 0.05            # rad, angle of R_ref^T R
# The lumped mass has no legs: require the landing to fit the leg's stroke. CoM at most 0.25 m
# below touchdown (0.55 m -> 0.30 m is a deep crouch for 0.25 + 0.28 m leg segments).
MAX_COM_DROP = 0.25
PLANT_SUBSTEP_S = 0.005   # midpoint rule: 0.03 rad per substep at 6 rad/s
FORCE_TOLERANCE_SCALE = 1e-6      # times f_z_max, for the cone and bound checks

# Independent check: the condensed form of the same QP solved by Clarabel (interior point)
# through qpsolvers, against OSQP (ADMM, eps 1e-5) on the sparse form. Primary criterion: the
# objective, to 5e-5 relative (OSQP's tolerance; measured 1e-5 at worst). The minimiser itself is
# weakly determined along flat directions: with the toes only, plans 7 N apart in net force and
# 0.02 m/s apart in velocity have objectives equal to 3e-7 relative; internal forces (a toe
# pushing against the other toe) cost only R = 1e-5 per N^2. Forces therefore agree to 10 N
# (3 % of f_z_max) and the predicted trajectories to 0.05 (m, rad, m/s, rad/s; 0.031 measured
# with the CoM-first weights of config/mpc.yaml).
AGREEMENT_COST_RELATIVE = 5e-5
AGREEMENT_STATE = 0.05
AGREEMENT_FORCE_N = 10.0
CLARABEL_TOLERANCES = dict(tol_gap_abs=1e-10, tol_gap_rel=1e-10, tol_feas=1e-10,
                           tol_ktratio=1e-9)


@pytest.fixture(scope='module')
def config():
    """The shipped parameter file, with the solver time limit off.

    On a shared machine timing must not decide a test's outcome.
    """
    return dataclasses.replace(load_mpc_config(CONFIG_PATH), osqp_time_limit_s=0.0)


@pytest.fixture(scope='module')
def model(config):
    return LumpedMassModel(config.mass, config.body_inertia_matrix(), config.gravity)


def touchdown_state(down_speed=0.0, pitch_rate=0.0, yaw_rate=0.0, euler=(0.0, 0.0, 0.0),
                    forward_speed=0.0):
    """A touchdown state over the contact centre, velocities as given (world frame)."""
    state = np.zeros(STATE_DIM)
    state[ORIENTATION] = euler
    centre = CONTACTS.mean(axis=0)
    state[POSITION] = (centre[0], centre[1], TOUCHDOWN_COM_HEIGHT)
    state[ANGULAR_VELOCITY] = (0.0, pitch_rate, yaw_rate)
    state[LINEAR_VELOCITY] = (forward_speed, 0.0, -down_speed)
    return state


def assert_forces_feasible(forces, config, mask=ALL_IN_CONTACT):
    """Every force of (..., NUM_CONTACTS, 3) in the pyramid and the bounds, zero off contact."""
    forces = np.asarray(forces).reshape(-1, NUM_CONTACTS, FORCE_DIM)
    tolerance = FORCE_TOLERANCE_SCALE * config.f_z_max
    mask = np.broadcast_to(mask, forces.shape[:2])
    normal = forces[..., 2]
    in_contact = forces[mask]
    assert np.all(in_contact[:, 2] >= config.f_z_min - tolerance)
    assert np.all(in_contact[:, 2] <= config.f_z_max + tolerance)
    assert np.all(np.abs(forces[..., 0]) <= config.mu * normal + tolerance)
    assert np.all(np.abs(forces[..., 1]) <= config.mu * normal + tolerance)
    assert np.all(np.abs(forces[~mask]) <= tolerance)


# ------------------------------------------------------------------------------------------
# Rotations and the Euler-rate map


def test_euler_rotation_round_trip():
    rng = np.random.default_rng(1)
    for _ in range(50):
        euler = rng.uniform([-np.pi, -1.5, -np.pi], [np.pi, 1.5, np.pi])
        rotation = euler_zyx_to_rotation(euler)
        assert np.allclose(rotation.T @ rotation, np.eye(3), atol=1e-12)
        assert np.allclose(rotation_to_euler_zyx(rotation), euler, atol=1e-9)


def test_euler_rate_map_matches_finite_difference_of_world_rotation():
    """Theta_dot = T^-1 omega_world, checked against R(t + h) = exp([omega] h) R(t)."""
    rng = np.random.default_rng(2)
    step = 1e-6
    for _ in range(20):
        euler = rng.uniform([-1.0, -1.2, -3.0], [1.0, 1.2, 3.0])
        omega = rng.normal(size=3)
        rotation_next = rotation_exp(omega * step) @ euler_zyx_to_rotation(euler)
        rate = (rotation_to_euler_zyx(rotation_next, near=euler) - euler) / step
        assert np.allclose(world_rate_to_euler_rate(euler) @ omega, rate, atol=1e-4)


def test_yaw_only_map_is_wrong_at_landing_pitch():
    """Why the exact map: at pitch 0.8 rad the Cheetah-style Rz(yaw)^T is off by ~40 %."""
    euler = np.array([0.0, 0.8, 0.3])
    omega = np.array([1.0, 0.0, 0.0])
    exact = world_rate_to_euler_rate(euler) @ omega
    yaw_only = rotation_z(euler[YAW]).T @ omega
    assert np.linalg.norm(exact - yaw_only) > 0.4 * np.linalg.norm(exact)


def test_euler_rate_map_refuses_gimbal_lock():
    with pytest.raises(ValueError, match='singularity'):
        world_rate_to_euler_rate([0.0, 1.5, 0.0])


# ------------------------------------------------------------------------------------------
# Lumped-mass model


@pytest.mark.parametrize('mass, inertia', [
    (0.0, [0.6, 0.55, 0.2]),
    (-1.0, [0.6, 0.55, 0.2]),
    (float('nan'), [0.6, 0.55, 0.2]),
    (21.0, [0.6, -0.55, 0.2]),
    (21.0, [0.6, 0.55]),
    (21.0, [[0.6, 0.1, 0.0], [0.0, 0.55, 0.0], [0.0, 0.0, 0.2]]),
    (21.0, [1.0, 0.1, 0.1]),
])
def test_model_rejects_bad_parameters(mass, inertia):
    with pytest.raises(ValueError):
        LumpedMassModel(mass, inertia)


def test_model_rejects_unknown_discretisation():
    with pytest.raises(ValueError, match='discretisation'):
        LumpedMassModel(21.0, [0.6, 0.55, 0.2], discretisation='rk4')


def test_euler_discretisation_is_eq_19(config):
    """'euler': A and B exactly as eq. (19), omega rows I_G^-1 [c_i - p]x dt, p_dot rows dt/m."""
    model = LumpedMassModel(config.mass, config.body_inertia_matrix(), discretisation='euler')
    euler = np.array([0.1, -0.3, 0.7])
    com = np.array([0.02, -0.01, 0.5])
    dt = 0.1
    a_disc, b_disc, g_hat = model.discrete_dynamics(euler, com, CONTACTS, dt)
    expected_a = np.eye(STATE_DIM)
    expected_a[ORIENTATION, ANGULAR_VELOCITY] = world_rate_to_euler_rate(euler) * dt
    expected_a[POSITION, LINEAR_VELOCITY] = np.eye(3) * dt
    assert np.allclose(a_disc, expected_a, atol=1e-15)
    rotation = euler_zyx_to_rotation(euler)
    inertia_inv = np.linalg.inv(rotation @ model.body_inertia @ rotation.T)
    for contact, point in enumerate(CONTACTS):
        columns = slice(FORCE_DIM * contact, FORCE_DIM * (contact + 1))
        arm = point - com
        cross = np.array([[0, -arm[2], arm[1]], [arm[2], 0, -arm[0]], [-arm[1], arm[0], 0]])
        assert np.allclose(b_disc[ANGULAR_VELOCITY, columns], inertia_inv @ cross * dt)
        assert np.allclose(b_disc[LINEAR_VELOCITY, columns], np.eye(3) * dt / config.mass)
        assert np.all(b_disc[ORIENTATION, columns] == 0.0)
        assert np.all(b_disc[POSITION, columns] == 0.0)
    assert np.allclose(g_hat[LINEAR_VELOCITY], [0.0, 0.0, -config.gravity * dt])


def test_zoh_discretisation_is_the_matrix_exponential(model):
    """'zoh' against scipy's expm of the augmented continuous system [[A, B, g], [0, 0, 0]]."""
    euler = np.array([0.2, 0.6, -1.0])
    com = np.array([0.0, 0.03, 0.45])
    dt = 0.1
    a_cont, b_cont, g_cont = model.continuous_dynamics(euler, com, CONTACTS)
    size = STATE_DIM + INPUT_DIM + 1
    augmented = np.zeros((size, size))
    augmented[:STATE_DIM, :STATE_DIM] = a_cont
    augmented[:STATE_DIM, STATE_DIM:STATE_DIM + INPUT_DIM] = b_cont
    augmented[:STATE_DIM, -1] = g_cont
    exponential = scipy.linalg.expm(augmented * dt)
    a_disc, b_disc, g_hat = model.discrete_dynamics(euler, com, CONTACTS, dt)
    assert np.allclose(a_disc, exponential[:STATE_DIM, :STATE_DIM], atol=1e-12)
    assert np.allclose(b_disc, exponential[:STATE_DIM, STATE_DIM:STATE_DIM + INPUT_DIM],
                       atol=1e-12)
    assert np.allclose(g_hat, exponential[:STATE_DIM, -1], atol=1e-12)


def test_rigid_body_free_flight_conserves_momentum_and_energy(model):
    """Free flight keeps world angular momentum and rotational energy.

    So the integrator has the gyroscopic term the MPC model drops; the CoM follows the parabola.
    """
    state = touchdown_state(down_speed=1.0, pitch_rate=6.0, yaw_rate=4.0,
                            euler=(0.1, 0.4, -0.2), forward_speed=0.5)
    state[ANGULAR_VELOCITY] += (0.5, 0.0, 0.0)  # off a principal axis: precession matters

    def momentum_and_energy(x):
        rotation = euler_zyx_to_rotation(x[ORIENTATION])
        world_inertia = rotation @ model.body_inertia @ rotation.T
        momentum = world_inertia @ x[ANGULAR_VELOCITY]
        return momentum, 0.5 * x[ANGULAR_VELOCITY] @ momentum

    zero_forces = np.zeros((NUM_CONTACTS, FORCE_DIM))
    duration = 0.3
    end = model.simulate_rigid_body(state, zero_forces, CONTACTS, duration, substeps=300)
    momentum_start, energy_start = momentum_and_energy(state)
    momentum_end, energy_end = momentum_and_energy(end)
    assert np.allclose(momentum_end, momentum_start, rtol=1e-4, atol=1e-6)
    assert energy_end == pytest.approx(energy_start, rel=1e-4)
    gravity = model.gravity_vector
    expected_com = (state[POSITION] + state[LINEAR_VELOCITY] * duration
                    + 0.5 * gravity * duration**2)
    assert np.allclose(end[POSITION], expected_com, atol=1e-12)
    # The linear model (no precession) does not keep the momentum here: the plant differs.
    assert not np.allclose(end[ANGULAR_VELOCITY], state[ANGULAR_VELOCITY], atol=1e-2)


def test_linear_step_agrees_with_rigid_body_for_a_short_step(model):
    """For a short step near rest the linear model and the nonlinear plant agree."""
    state = touchdown_state(down_speed=0.5, pitch_rate=0.2)
    forces = np.tile([5.0, -3.0, 60.0], (NUM_CONTACTS, 1))
    dt = 1e-3
    linear = model.step(state, forces, CONTACTS, dt)
    nonlinear = model.simulate_rigid_body(state, forces, CONTACTS, dt, substeps=10)
    change = np.abs(nonlinear - state).max()
    assert np.abs(linear - nonlinear).max() < 1e-3 * change


def test_model_rejects_bad_arrays(model):
    state = touchdown_state()
    forces = np.zeros((NUM_CONTACTS, FORCE_DIM))
    with pytest.raises(ValueError, match='shape'):
        model.step(state[:-1], forces, CONTACTS, 0.1)
    with pytest.raises(ValueError, match='shape'):
        model.step(state, forces[:-1], CONTACTS, 0.1)
    with pytest.raises(ValueError, match='NaN'):
        model.step(state, np.full_like(forces, np.nan), CONTACTS, 0.1)
    with pytest.raises(ValueError):
        model.step(state, forces, CONTACTS, 0.0)


# ------------------------------------------------------------------------------------------
# Reference


def test_reference_follows_the_paper(config):
    state = touchdown_state(down_speed=3.0, pitch_rate=4.0, euler=(0.05, 1.1, 2.0))
    reference = LandingReference(state, config.height_offset, config.pitch_limit)
    setpoint = reference.setpoint(CONTACTS)
    assert np.allclose(setpoint[POSITION][:2], CONTACTS.mean(axis=0)[:2])
    assert setpoint[POSITION][2] == pytest.approx(TOUCHDOWN_COM_HEIGHT + 0.05)
    assert setpoint[ROLL] == 0.0      # the landing posture is upright in roll
    assert setpoint[PITCH] == pytest.approx(0.8)
    assert setpoint[YAW] == pytest.approx(2.0)
    assert np.all(setpoint[ANGULAR_VELOCITY] == 0.0)
    assert np.all(setpoint[LINEAR_VELOCITY] == 0.0)
    nose_up = LandingReference(touchdown_state(euler=(0.0, -1.3, 0.0)), 0.05, 0.8)
    assert nose_up.orientation[PITCH] == pytest.approx(-0.8)
    # With the plan's landing posture known, its roll and pitch are the set-point's.
    planned = LandingReference(state, 0.05, 0.8, landing_tilt=(0.02, -0.1))
    assert np.allclose(planned.orientation, (0.02, -0.1, 2.0))
    with pytest.raises(ValueError, match='landing_tilt'):
        LandingReference(state, 0.05, 0.8, landing_tilt=(math.nan, 0.0))
    # And its yaw, the turn nearest the touchdown yaw (a spin planned to pi, landed at 2.0
    # rad, or one turn later at 2.0 + 2 pi).
    spun = LandingReference(state, 0.05, 0.8, landing_yaw=math.pi)
    assert spun.orientation[YAW] == pytest.approx(math.pi)
    later = LandingReference(touchdown_state(euler=(0.0, 0.0, 2.0 + 2 * math.pi)), 0.05, 0.8,
                             landing_yaw=-math.pi)
    assert later.orientation[YAW] == pytest.approx(3 * math.pi)
    with pytest.raises(ValueError, match='landing_yaw'):
        LandingReference(state, 0.05, 0.8, landing_yaw=math.inf)
    trajectory = reference.trajectory(CONTACTS, config.horizon)
    assert trajectory.shape == (config.horizon, STATE_DIM)
    assert np.all(trajectory == setpoint)


def test_reference_height_is_capped_at_the_stand_over_the_contacts():
    # Touchdown CoM 0.8 m + 0.05: above a 0.6 m stand over contacts at z = 0, and over a
    # 0.25 m table the cap is 0.85 m, so the latched 0.85 m holds.
    state = touchdown_state()
    state[POSITION.start + 2] = 0.8
    reference = LandingReference(state, 0.05, 0.8, max_height=0.6)
    assert reference.height == pytest.approx(0.85)
    assert reference.setpoint(CONTACTS)[POSITION][2] == pytest.approx(
        CONTACTS[:, 2].mean() + 0.6)
    on_table = CONTACTS + np.array([0.0, 0.0, 0.25])
    assert reference.setpoint(on_table)[POSITION][2] == pytest.approx(
        min(0.85, on_table[:, 2].mean() + 0.6))
    with pytest.raises(ValueError, match='max_height'):
        LandingReference(state, 0.05, 0.8, max_height=-1.0)


def test_reference_uses_the_contacts_passed_in():
    reference = LandingReference(touchdown_state(), 0.05, 0.8)
    moved = CONTACTS + np.array([0.3, -0.2, 0.1])
    assert np.allclose(reference.setpoint(moved)[POSITION][:2],
                       CONTACTS.mean(axis=0)[:2] + (0.3, -0.2))
    left_only = np.array([True, True, False, False])
    assert np.allclose(contact_centre(CONTACTS, left_only), CONTACTS[:2].mean(axis=0))
    with pytest.raises(ValueError, match='no contact'):
        reference.setpoint(CONTACTS, np.zeros(NUM_CONTACTS, dtype=bool))


# ------------------------------------------------------------------------------------------
# Configuration


def test_config_file_loads_and_is_checked():
    config = load_mpc_config(CONFIG_PATH)
    # The paper's dt and horizon; solved at 30 Hz, not its 10 Hz (config/mpc.yaml says why).
    assert (config.dt, config.horizon, config.rate_hz) == (0.1, 15, 30.0)
    assert len(config.q_diag) == STATE_DIM
    parameters = dataclasses.asdict(config)
    with pytest.raises(ValueError, match='unknown'):
        MpcConfig.from_parameters({**parameters, 'horizn': 15})
    missing = dict(parameters)
    del missing['mu']
    with pytest.raises(ValueError, match='missing'):
        MpcConfig.from_parameters(missing)
    with pytest.raises(ValueError, match='f_z_min'):
        dataclasses.replace(config, f_z_min=500.0)
    with pytest.raises(ValueError, match='q_diag'):
        dataclasses.replace(config, q_diag=(1.0,) * (STATE_DIM - 1))
    with pytest.raises(ValueError, match='horizon'):
        dataclasses.replace(config, horizon=0)


# ------------------------------------------------------------------------------------------
# The QP


def test_condensed_qp_matches_the_direct_construction(config, model):
    """The condensed Hessian and gradient equal S_u^T Q S_u + R and S_u^T Q (X_free - X_ref).

    S_u and X_free are built here step by step (matrix powers of A) from the model's own
    discrete_dynamics, independently of the A^k = I + k (A - I) shortcut of the library.
    """
    mpc = LandingMpc(config)
    state = touchdown_state(down_speed=2.0, pitch_rate=-3.0, yaw_rate=1.0,
                            euler=(0.1, 0.5, 0.2))
    reference = LandingReference(state, 0.05, 0.8).trajectory(CONTACTS, config.horizon)
    qp = mpc.build_condensed_qp(state, CONTACTS, ALL_IN_CONTACT, reference)
    a_disc, b_disc, g_hat = model.discrete_dynamics(state[ORIENTATION], state[POSITION],
                                                    CONTACTS, config.dt)
    horizon = config.horizon
    input_response = np.zeros((horizon * STATE_DIM, horizon * INPUT_DIM))
    free = np.zeros((horizon, STATE_DIM))
    x = state
    for row in range(horizon):
        x = a_disc @ x + g_hat
        free[row] = x
        for col in range(row + 1):
            block = np.linalg.matrix_power(a_disc, row - col) @ b_disc
            input_response[row * STATE_DIM:(row + 1) * STATE_DIM,
                           col * INPUT_DIM:(col + 1) * INPUT_DIM] = block
    weights = np.tile(config.q_diag, horizon)
    hessian = input_response.T @ (weights[:, None] * input_response)
    hessian += config.r_weight * np.eye(horizon * INPUT_DIM)
    gradient = input_response.T @ (weights * (free - reference).ravel())
    assert np.allclose(qp.free_response, free, atol=1e-12)
    assert np.allclose(qp.hessian, hessian, rtol=1e-10, atol=1e-10 * np.abs(hessian).max())
    assert np.allclose(qp.gradient, gradient, rtol=1e-10, atol=1e-10 * np.abs(gradient).max())


@pytest.mark.parametrize('mask', [
    ALL_IN_CONTACT,
    np.array([True, False, True, False]),  # toes only: heels must carry nothing
])
@pytest.mark.parametrize('down_speed, pitch_rate, yaw_rate', [(4.0, 6.0, -4.0), (1.0, -2.0, 3.0)])
def test_osqp_agrees_with_clarabel(config, mask, down_speed, pitch_rate, yaw_rate):
    """OSQP on the sparse QP against Clarabel (via qpsolvers) on the condensed form of it."""
    assert 'clarabel' in qpsolvers.available_solvers
    mpc = LandingMpc(config)
    state = touchdown_state(down_speed, pitch_rate, yaw_rate)
    reference = LandingReference(state, 0.05, 0.8).setpoint(CONTACTS)
    solution = mpc.solve(state, CONTACTS, mask, reference)
    assert solution.success, solution.status
    qp = mpc.build_condensed_qp(state, CONTACTS, mask, reference)
    # Clarabel too needs the problem scaled (forces in weight per contact, unit Hessian norm);
    # unscaled it stops at 'AlmostSolved' 1e-4 above the optimum.
    scale = mpc.force_scale
    hessian = qp.hessian * scale**2
    normaliser = np.abs(hessian).max()
    matrix = qp.constraint_matrix.toarray()
    upper_rows = np.isfinite(qp.upper)
    lower_rows = np.isfinite(qp.lower)
    problem = qpsolvers.Problem(
        sparse.csc_matrix(hessian / normaliser), qp.gradient * scale / normaliser,
        sparse.csc_matrix(np.vstack([matrix[upper_rows], -matrix[lower_rows]])),
        np.concatenate([qp.upper[upper_rows], -qp.lower[lower_rows]]) / scale)
    result = qpsolvers.solve_problem(problem, solver='clarabel', **CLARABEL_TOLERANCES)
    assert result.found, result.extras
    reference_forces = result.x * scale
    assert solution.cost == pytest.approx(qp.cost(reference_forces), rel=AGREEMENT_COST_RELATIVE)
    assert np.abs(qp.predict(reference_forces) - solution.predicted_states).max() < \
        AGREEMENT_STATE
    assert np.abs(solution.forces.ravel() - reference_forces).max() < AGREEMENT_FORCE_N
    assert_forces_feasible(solution.forces, config, mask)
    assert np.all(solution.forces[:, ~mask] == 0.0)
    if down_speed >= 4.0:
        # The hard landing makes the bounds bite: the check covers active constraints.
        assert (solution.forces[..., 2] > config.f_z_max - 0.05).any()


def test_solution_is_consistent(config, model):
    mpc = LandingMpc(config)
    state = touchdown_state(down_speed=1.0, pitch_rate=2.0)
    reference = LandingReference(state, 0.05, 0.8).setpoint(CONTACTS)
    solution = mpc.solve(state, CONTACTS, ALL_IN_CONTACT, reference)
    assert isinstance(solution, MpcSolution)
    assert solution.success and not solution.from_fallback and solution.status == 'solved'
    assert solution.forces.shape == (config.horizon, NUM_CONTACTS, FORCE_DIM)
    assert solution.predicted_states.shape == (config.horizon + 1, STATE_DIM)
    assert solution.reference_states.shape == (config.horizon + 1, STATE_DIM)
    assert np.all(solution.predicted_states[0] == state)
    # The prediction is the linear model, linearised at the initial state, under the forces.
    a_disc, b_disc, g_hat = model.discrete_dynamics(state[ORIENTATION], state[POSITION],
                                                    CONTACTS, config.dt)
    x = state
    for step in range(config.horizon):
        x = a_disc @ x + b_disc @ solution.forces[step].ravel() + g_hat
        assert np.allclose(solution.predicted_states[step + 1], x, atol=1e-9)
    assert np.allclose(solution.predicted_states[1],
                       model.step(state, solution.forces[0], CONTACTS, config.dt))
    assert solution.solve_time_s > 0.0 and solution.iterations > 0
    assert solution.max_constraint_violation < 1e-2


def test_set_body_inertia_solves_as_a_fresh_build(config):
    """A touchdown's inertia set on a built MPC gives the solution of an MPC built with it."""
    touchdown_inertia = (1.26, 1.01, 0.38, 0.02, -0.05, 0.01)   # a tucked landing posture
    state = touchdown_state(down_speed=2.0, pitch_rate=-6.0, yaw_rate=1.0)
    reference = LandingReference(state, 0.05, 0.8).setpoint(CONTACTS)
    fresh = LandingMpc(dataclasses.replace(config, body_inertia=touchdown_inertia))
    reused = LandingMpc(config)
    reused.set_body_inertia(touchdown_inertia)
    assert reused.config == fresh.config
    assert np.array_equal(reused.model.body_inertia, fresh.model.body_inertia)
    expected = fresh.solve(state, CONTACTS, ALL_IN_CONTACT, reference)
    solution = reused.solve(state, CONTACTS, ALL_IN_CONTACT, reference)
    assert solution.success and expected.success
    assert np.allclose(solution.forces, expected.forces, rtol=0.0, atol=1e-9)
    # The standing inertia would plan other forces for this spin: the setter changed the model.
    standing = LandingMpc(config).solve(state, CONTACTS, ALL_IN_CONTACT, reference)
    assert np.abs(standing.forces - expected.forces).max() > 1.0
    # A non-inertia is refused and the model stays as it was.
    with pytest.raises(ValueError, match='body_inertia'):
        reused.set_body_inertia((1.0, 1.0, 5.0))        # violates the triangle inequality
    assert reused.config == fresh.config


def test_yaw_reference_is_unwrapped(config):
    """A yaw set-point 2 pi away from the state is the same orientation: no spin is planned."""
    mpc = LandingMpc(config)
    state = touchdown_state(euler=(0.0, 0.0, 3.0))
    reference = LandingReference(state, 0.05, 0.8).setpoint(CONTACTS)
    reference[YAW] -= 2.0 * math.pi
    qp = mpc.build_condensed_qp(state, CONTACTS, ALL_IN_CONTACT, reference)
    assert np.allclose(qp.reference[:, YAW], 3.0)


# ------------------------------------------------------------------------------------------
# Fault handling


@pytest.fixture()
def mpc_and_inputs(config):
    mpc = LandingMpc(config)
    state = touchdown_state(down_speed=2.0, pitch_rate=3.0)
    reference = LandingReference(state, 0.05, 0.8).setpoint(CONTACTS)
    return mpc, state, reference


@pytest.mark.parametrize('field', ['state', 'contacts', 'reference'])
@pytest.mark.parametrize('bad_value', [np.nan, np.inf])
def test_non_finite_input_is_refused(mpc_and_inputs, field, bad_value):
    mpc, state, reference = mpc_and_inputs
    inputs = {'state': state.copy(), 'contacts': CONTACTS.copy(),
              'reference': reference.copy()}
    inputs[field].flat[1] = bad_value
    with pytest.raises(ValueError, match='NaN or inf'):
        mpc.solve(inputs['state'], inputs['contacts'], ALL_IN_CONTACT, inputs['reference'])


@pytest.mark.parametrize('field, bad_shape', [
    ('state', (STATE_DIM - 1,)),
    ('contacts', (NUM_CONTACTS - 1, 3)),
    ('contacts', (NUM_CONTACTS, 2)),
    ('mask', (NUM_CONTACTS + 1,)),
    ('mask', (3, NUM_CONTACTS)),
    ('reference', (STATE_DIM + 1,)),
    ('reference', (14, STATE_DIM)),
])
def test_wrong_shape_is_refused(mpc_and_inputs, field, bad_shape):
    mpc, state, reference = mpc_and_inputs
    inputs = {'state': state, 'contacts': CONTACTS, 'mask': ALL_IN_CONTACT,
              'reference': reference}
    inputs[field] = np.ones(bad_shape)
    with pytest.raises(ValueError, match='shape'):
        mpc.solve(inputs['state'], inputs['contacts'], inputs['mask'], inputs['reference'])


def test_mask_must_be_boolean(mpc_and_inputs):
    mpc, state, reference = mpc_and_inputs
    with pytest.raises(ValueError, match='booleans'):
        mpc.solve(state, CONTACTS, np.full(NUM_CONTACTS, 0.5), reference)


def test_no_contact_is_refused(mpc_and_inputs):
    mpc, state, reference = mpc_and_inputs
    with pytest.raises(NoContactError):
        mpc.solve(state, CONTACTS, np.zeros(NUM_CONTACTS, dtype=bool), reference)
    # Contact later in the horizon is not enough: the MPC starts in contact or not at all.
    later = np.zeros((mpc.horizon, NUM_CONTACTS), dtype=bool)
    later[1:] = True
    with pytest.raises(ValueError, match='no contact'):
        mpc.solve(state, CONTACTS, later, reference)


class _BrokenBoundsMpc(LandingMpc):
    """A LandingMpc whose f_z bounds can be broken on demand, to reach the solver's failures."""

    broken_bounds = None

    def _force_bounds(self, mask):
        if self.broken_bounds is None:
            return super()._force_bounds(mask)
        lower, upper = self.broken_bounds
        return np.full(mask.shape, lower), np.full(mask.shape, upper)


@pytest.mark.parametrize('bounds, expected_status', [
    # -2 <= f_z <= -1 with |f_x| <= mu f_z: no force satisfies both; OSQP detects it.
    ((-2.0, -1.0), 'primal infeasible'),
    # f_z_min > f_z_max: refused before OSQP (whose update() would ignore it silently).
    ((10.0, 5.0), 'lower bound is above'),
])
def test_infeasible_problem_returns_last_good_solution_shifted(config, bounds, expected_status):
    # At 10 Hz a call's period is one step, so the shifts are whole steps: 1, then 2.
    mpc = _BrokenBoundsMpc(dataclasses.replace(config, rate_hz=PAPER_RATE_HZ))
    state = touchdown_state(down_speed=2.0, pitch_rate=3.0)
    reference = LandingReference(state, 0.05, 0.8).setpoint(CONTACTS)
    good = mpc.solve(state, CONTACTS, ALL_IN_CONTACT, reference)
    assert good.success
    mpc.broken_bounds = bounds
    first = mpc.solve(state, CONTACTS, ALL_IN_CONTACT, reference)
    second = mpc.solve(state, CONTACTS, ALL_IN_CONTACT, reference)
    for failed, shift in ((first, 1), (second, 2)):
        assert not failed.success and failed.from_fallback
        assert expected_status in failed.status and 'shifted by' in failed.status
        assert np.array_equal(failed.forces[:-shift], good.forces[shift:])
        assert np.array_equal(failed.forces[-1], good.forces[-1])
        assert np.array_equal(failed.predicted_states[:-shift], good.predicted_states[shift:])
    # The MPC recovers as soon as the problem is sound again.
    mpc.broken_bounds = None
    recovered = mpc.solve(state, CONTACTS, ALL_IN_CONTACT, reference)
    assert recovered.success and not recovered.from_fallback


def test_fallback_shift_counts_the_time_of_the_calls(config):
    # The impact's early re-solve (LandingController) calls the MPC after 30 ms, not a period:
    # a failure there keeps the last good solution's first step, the next one shifts by one.
    mpc = _BrokenBoundsMpc(config)
    state = touchdown_state(down_speed=2.0, pitch_rate=3.0)
    reference = LandingReference(state, 0.05, 0.8).setpoint(CONTACTS)
    good = mpc.solve(state, CONTACTS, ALL_IN_CONTACT, reference)
    mpc.broken_bounds = (-2.0, -1.0)
    early = mpc.solve(state, CONTACTS, ALL_IN_CONTACT, reference, elapsed_s=0.03)
    assert early.from_fallback and 'shifted by 0 step' in early.status
    assert np.array_equal(early.forces, good.forces)
    later = mpc.solve(state, CONTACTS, ALL_IN_CONTACT, reference, elapsed_s=config.dt)
    assert later.from_fallback and np.array_equal(later.forces[:-1], good.forces[1:])
    for bad in (float('nan'), -0.01):
        with pytest.raises(ValueError, match='elapsed_s'):
            mpc.solve(state, CONTACTS, ALL_IN_CONTACT, reference, elapsed_s=bad)


def test_not_converged_without_history_returns_gravity_compensation(config):
    mpc = LandingMpc(dataclasses.replace(config, osqp_max_iter=1))
    state = touchdown_state(down_speed=4.0, pitch_rate=6.0)
    reference = LandingReference(state, 0.05, 0.8).setpoint(CONTACTS)
    mask = np.array([True, True, True, False])
    solution = mpc.solve(state, CONTACTS, mask, reference)
    assert not solution.success and solution.from_fallback
    assert 'maximum iterations' in solution.status
    weight_share = config.mass * config.gravity / mask.sum()
    assert np.allclose(solution.forces[:, mask, 2], weight_share)
    assert np.all(solution.forces[:, ~mask] == 0.0)
    assert np.allclose(solution.forces[..., :2], 0.0)


# ------------------------------------------------------------------------------------------
# Closed loop on the nonlinear rigid body


def run_closed_loop(config, model, state, rate_hz):
    """Re-solve at rate_hz, hold the first force; return the trajectory and the solutions."""
    mpc = LandingMpc(dataclasses.replace(config, rate_hz=rate_hz))
    reference = LandingReference(state, config.height_offset, config.pitch_limit)
    hold = 1.0 / rate_hz
    substeps = max(1, round(hold / PLANT_SUBSTEP_S))
    times, states, setpoints, solutions = [0.0], [state], [], []
    for tick in range(round(END_TIME_S * rate_hz)):
        setpoint = reference.setpoint(CONTACTS)
        solution = mpc.solve(state, CONTACTS, ALL_IN_CONTACT, setpoint)
        state = model.simulate_rigid_body(state, solution.forces[0], CONTACTS, hold, substeps)
        times.append((tick + 1) * hold)
        states.append(state)
        setpoints.append(setpoint)
        solutions.append(solution)
    return np.array(times), np.array(states), np.array(setpoints), solutions


def assert_settles(config, times, states, setpoints, solutions):
    for solution in solutions:
        assert solution.success, solution.status
        assert_forces_feasible(solution.forces[0], config)
    assert states[:, POSITION][:, 2].min() >= TOUCHDOWN_COM_HEIGHT - MAX_COM_DROP
    for time_s, state, setpoint in zip(times[1:], states[1:], setpoints, strict=True):
        if time_s < SETTLE_TIME_S - 1e-9:
            continue
        angle = rotation_angle_between(euler_zyx_to_rotation(state[ORIENTATION]),
                                       euler_zyx_to_rotation(setpoint[ORIENTATION]))
        assert np.linalg.norm(state[LINEAR_VELOCITY]) < TOLERANCE_LINEAR_SPEED, time_s
        assert np.linalg.norm(state[ANGULAR_VELOCITY]) < TOLERANCE_ANGULAR_SPEED, time_s
        assert np.linalg.norm(state[POSITION] - setpoint[POSITION]) < TOLERANCE_POSITION, time_s
        assert angle < TOLERANCE_ANGLE, time_s


# (down speed m/s, pitch rate rad/s, yaw rate rad/s)
PAPER_RATE_CASES = [
    (0.5, 0.0, 0.0),
    (4.0, 0.0, -4.0),
    (4.0, 3.0, 4.0),
    (4.0, -3.0, -4.0),
    (4.0, 3.0, -4.0),
    (4.0, -3.0, 4.0),
    (2.0, 6.0, 4.0),
    (2.0, -6.0, -4.0),
    (0.5, 6.0, -4.0),
]
CORNER_CASES = [
    (4.0, 6.0, 4.0),
    (4.0, -6.0, -4.0),
    (4.0, 6.0, -4.0),
    (4.0, -6.0, 4.0),
    (4.0, 4.0, 4.0),
    (3.0, -6.0, 4.0),
]


@pytest.mark.parametrize('down_speed, pitch_rate, yaw_rate', PAPER_RATE_CASES)
def test_closed_loop_at_paper_rate(config, model, down_speed, pitch_rate, yaw_rate):
    state = touchdown_state(down_speed, pitch_rate, yaw_rate)
    assert_settles(config, *run_closed_loop(config, model, state, rate_hz=PAPER_RATE_HZ))


@pytest.mark.parametrize('rate_hz', [20.0, 30.0])
@pytest.mark.parametrize('down_speed, pitch_rate, yaw_rate', CORNER_CASES)
def test_closed_loop_corners_at_higher_rates(config, model, down_speed, pitch_rate, yaw_rate,
                                             rate_hz):
    # 30 Hz: the configured rate.
    state = touchdown_state(down_speed, pitch_rate, yaw_rate)
    assert_settles(config, *run_closed_loop(config, model, state, rate_hz=rate_hz))


def test_closed_loop_pitched_touchdown(config, model):
    """Landing with the body pitched beyond the limit: the reference clips pitch to 0.8 rad."""
    state = touchdown_state(down_speed=2.0, pitch_rate=-2.0, euler=(0.0, 1.0, 0.5))
    trajectory = run_closed_loop(config, model, state, rate_hz=PAPER_RATE_HZ)
    assert trajectory[2][-1][PITCH] == pytest.approx(config.pitch_limit)
    assert_settles(config, *trajectory)
