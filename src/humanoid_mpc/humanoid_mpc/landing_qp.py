"""The landing MPC's QP, eq. (20)-(21), solved with OSQP.

    min    sum_{k=0}^{N-1} ||x(k+1) - x_ref(k+1)||^2_Q + ||f(k)||^2_R
    s.t.   x(k+1) = A x(k) + B f(k) + g_hat,  x(0) = measured state,
           |f_x| <= mu f_z,  |f_y| <= mu f_z,  f_z_min <= f_z <= f_z_max   (in contact),
           f = 0                                                          (not in contact).

The model is LTI over the horizon (the paper's choice: linearised at the current state).

Form solved: sparse (states and forces both decision variables, the dynamics as equality rows),
not condensed. Measured on this problem: the condensed Hessian S_u^T Q S_u + R has eigenvalues
from R = 1e-5 (internal and late forces) to ~4e3; OSQP's ADMM then stops at its tolerance 13-32 %
above the optimum on hard landings (170 N off in the net vertical force) or needs > 4000
iterations for eps 1e-7, and every solve refactors a dense 180 x 180 block (2.6 ms). The sparse
form with the forces in units of weight per contact (``force_scale``) is well scaled for ADMM:
75-225 iterations from a cold start to within ~1e-5 of the optimum, a constant diagonal P and a
banded KKT matrix that refactors in ~0.5 ms.

OSQP is set up once with a fixed sparsity pattern. Per solve only ``Ax`` (the A and B blocks),
``q`` (the reference), ``l`` and ``u`` (x(0) and the force bounds) change: update(Ax=, q=, l=,
u=), warm-started with the previous solution shifted in time. A contact out of contact gets
0 <= f_z <= 0, which with the pyramid rows forces f_x = f_y = 0 without a change of pattern.

The condensed form of the same QP (``LandingMpc.build_condensed_qp``) is kept for analysis and as
an independent cross-check (tests solve it with Clarabel).

Output forces are the forces of the ground on the robot, world frame, N, in the contact order of
``humanoid_description.joints.CONTACT_NAMES``.
"""

import dataclasses
import math
import time

import numpy as np
import osqp
import scipy.sparse as sparse
from humanoid_description.joints import NUM_CONTACTS

from humanoid_mpc.config import MpcConfig
from humanoid_mpc.lumped_mass import (
    ANGULAR_VELOCITY,
    FORCE_DIM,
    INPUT_DIM,
    LINEAR_VELOCITY,
    ORIENTATION,
    POSITION,
    STATE_DIM,
    LumpedMassModel,
    as_contacts,
    as_state,
)
from humanoid_mpc.reference import as_contact_mask
from humanoid_mpc.rotation import ROLL, YAW, wrap_angle

FORCE_X, FORCE_Y, FORCE_Z = 0, 1, 2
# Rows per contact and step: f_x - mu f_z <= 0, f_x + mu f_z >= 0, the same for y, and
# f_z_min <= f_z <= f_z_max.
PYRAMID_ROWS = 5
NORMAL_ROW = 4
ROWS_PER_STEP = NUM_CONTACTS * PYRAMID_ROWS

STATUS_SOLVED = 'solved'
# A time shift is rounded down to whole steps; this absorbs float error in elapsed / dt.
_STEP_ROUNDING = 1e-9


class NoContactError(ValueError):
    """No contact point is in contact now: the landing MPC has nothing to push with."""


@dataclasses.dataclass(frozen=True)
class MpcSolution:
    """One solution of the landing MPC.

    forces: (N, NUM_CONTACTS, 3) ground-reaction forces on the robot, world frame, N; forces[k]
        is held over [k dt, (k + 1) dt).
    predicted_states: (N + 1, 12), row 0 the state the MPC started from, then the model's
        prediction under ``forces``.
    reference_states: (N + 1, 12), row k the reference for predicted_states[k] (row 0 is not
        penalised: the initial state is fixed).
    status: 'solved', or what went wrong and what was returned instead.
    solve_time_s: wall time of the whole solve() call (build and OSQP), s.
    iterations: OSQP's ADMM iterations.
    success: the QP was solved now and these are its (projected) forces.
    from_fallback: these forces are the last good solution shifted in time (or, with none,
        gravity-compensation forces), not the solution of the current problem.
    cost: the objective of eq. (20) along predicted_states and forces (NaN for a fallback).
    max_constraint_violation: N, of OSQP's raw solution before the projection onto the
        constraints (the solver stops at a tolerance; the forces returned satisfy the
        constraints to round-off). NaN for a fallback.
    dt: s, the step of the horizon.
    """

    forces: np.ndarray
    predicted_states: np.ndarray
    reference_states: np.ndarray
    status: str
    solve_time_s: float
    iterations: int
    success: bool
    from_fallback: bool
    cost: float
    max_constraint_violation: float
    dt: float


@dataclasses.dataclass(frozen=True)
class CondensedQp:
    """The QP in condensed form: min 1/2 U^T P U + q^T U s.t. l <= G U <= u, U the forces (N).

    hessian: dense symmetric (n, n), P = S_u^T Q S_u + R. gradient: (n,), S_u^T Q (X_free -
    X_ref). constraint_matrix: sparse (m, n), G. lower, upper: (m,). state_matrix, input_matrix,
    gravity_offset: A (12, 12), B (12, INPUT_DIM), g_hat (12,). free_response: (N, 12), x(1..N)
    with zero forces. reference: (N, 12), x_ref(1..N) after angle unwrapping. state: (12,),
    x(0). state_weights: (N * 12,), diag Q over the horizon. force_weight: R. contact_mask:
    (N, NUM_CONTACTS). normal_force_lower, normal_force_upper: (N, NUM_CONTACTS), N.
    """

    hessian: np.ndarray
    gradient: np.ndarray
    constraint_matrix: sparse.csc_matrix
    lower: np.ndarray
    upper: np.ndarray
    state_matrix: np.ndarray
    input_matrix: np.ndarray
    gravity_offset: np.ndarray
    free_response: np.ndarray
    reference: np.ndarray
    state: np.ndarray
    state_weights: np.ndarray
    force_weight: float
    contact_mask: np.ndarray
    normal_force_lower: np.ndarray
    normal_force_upper: np.ndarray

    @property
    def horizon(self):
        """N."""
        return self.reference.shape[0]

    def predict(self, forces):
        """States x(0..N) (N + 1, 12) under forces (N * INPUT_DIM,) by the model's recursion."""
        return _predict(self.state_matrix, self.input_matrix, self.gravity_offset, self.state,
                        forces)

    def cost(self, forces, states=None):
        """The objective of eq. (20) under ``forces`` (states: their prediction, if known)."""
        forces = np.asarray(forces, dtype=float).ravel()
        states = self.predict(forces) if states is None else states
        error = (states[1:] - self.reference).ravel()
        return float(error @ (self.state_weights * error) + self.force_weight * forces @ forces)


class LandingMpc:
    """Landing MPC on the lumped-mass model; OSQP set up once, updated and warm-started."""

    def __init__(self, config):
        """Build the model and set up OSQP with the fixed sparsity pattern of the sparse QP."""
        if not isinstance(config, MpcConfig):
            raise TypeError(f'config must be an MpcConfig, not {type(config).__name__}')
        self._config = config
        self._model = LumpedMassModel(config.mass, config.body_inertia_matrix(),
                                      gravity=config.gravity,
                                      discretisation=config.discretisation)
        self._horizon = config.horizon
        # Decision variables: x(1..N) then v(0..N-1) with f = force_scale v. In N the forces are
        # ~100x the states and ADMM converges badly; in units of weight per contact both are O(1).
        self._force_scale = config.mass * config.gravity / NUM_CONTACTS
        self._num_state_vars = self._horizon * STATE_DIM
        self._num_variables = self._num_state_vars + self._horizon * INPUT_DIM
        self._num_dynamics_rows = self._horizon * STATE_DIM
        self._num_constraints = self._num_dynamics_rows + self._horizon * ROWS_PER_STEP
        self._step_weights = np.asarray(config.q_diag, dtype=float)
        self._state_weights = np.tile(self._step_weights, self._horizon)
        template, pattern = self._constraint_template(config.mu)
        # Nonzeros in CSC order (column by column): the order of Ax in update().
        pattern_cols, pattern_rows = np.nonzero(pattern.T)
        self._pattern_rows, self._pattern_cols = pattern_rows, pattern_cols
        self._constraint_indptr = np.concatenate([[0], np.cumsum(pattern.sum(axis=0))])
        self._constant_data = template[pattern_rows, pattern_cols]
        self._a_data_index, self._b_data_index = self._model_data_indices(pattern)
        hessian_diagonal = np.concatenate([
            self._state_weights,
            np.full(self._horizon * INPUT_DIM, config.r_weight * self._force_scale**2)])
        self._solver = osqp.OSQP()
        settings = dict(verbose=False, eps_abs=config.osqp_eps_abs,
                        eps_rel=config.osqp_eps_rel, max_iter=config.osqp_max_iter,
                        polishing=config.osqp_polishing, warm_starting=True)
        if config.osqp_time_limit_s > 0.0:
            settings['time_limit'] = config.osqp_time_limit_s
        self._solver.setup(sparse.diags(hessian_diagonal, format='csc'),
                           np.zeros(self._num_variables), self._constraint_csc(self._constant_data),
                           np.zeros(self._num_constraints), np.zeros(self._num_constraints),
                           **settings)
        self._last_good = None
        self._last_dual = np.zeros(self._num_constraints)
        self._time_since_good = 0.0

    @property
    def config(self):
        """The MpcConfig this MPC was built with."""
        return self._config

    @property
    def model(self):
        """The LumpedMassModel of the predictions."""
        return self._model

    @property
    def horizon(self):
        """N, the number of steps of the horizon."""
        return self._horizon

    @property
    def dt(self):
        """The step of the horizon, s."""
        return self._config.dt

    @property
    def force_scale(self):
        """N per unit of the solver's force variables (weight per contact)."""
        return self._force_scale

    def set_body_inertia(self, body_inertia):
        """Predict with another body inertia (config.body_inertia's form: 3 or 6 values).

        The inertia enters only the input matrix, which every solve writes into the QP anew,
        so OSQP is not set up again: a touchdown's posture changes the model without the
        ~10 ms of building a LandingMpc on the landing's first, most urgent solve.
        ValueError if it is not a valid inertia (and then nothing changes).
        """
        config = dataclasses.replace(self._config, body_inertia=tuple(body_inertia))
        self._model = LumpedMassModel(config.mass, config.body_inertia_matrix(),
                                      gravity=config.gravity,
                                      discretisation=config.discretisation)
        self._config = config

    def reset(self):
        """Forget the last good solution and the warm start (call at every new touchdown)."""
        self._last_good = None
        self._last_dual = np.zeros(self._num_constraints)
        self._time_since_good = 0.0
        self._solver.warm_start(x=np.zeros(self._num_variables),
                                y=np.zeros(self._num_constraints))

    def build_condensed_qp(self, state, contacts, contact_mask, reference):
        """The same QP in condensed form (forces only), for analysis and cross-checks."""
        state, contacts, mask, reference = self._checked_inputs(state, contacts, contact_mask,
                                                                reference)
        state_matrix, input_matrix, gravity_offset = self._dynamics(state, contacts)
        horizon = self._horizon
        nilpotent = state_matrix - np.eye(STATE_DIM)
        steps = np.arange(1, horizon + 1)[:, None]
        # A^k = I + k (A - I) since (A - I)^2 = 0, so x(k) = x0 + k N x0 + k g + k(k-1)/2 N g
        # and block (i, j) of S_u is B + (i - j) (A - I) B for i >= j.
        free_response = (state + steps * (nilpotent @ state) + steps * gravity_offset
                         + 0.5 * steps * (steps - 1) * (nilpotent @ gravity_offset))
        lag = np.subtract.outer(np.arange(horizon), np.arange(horizon))
        input_response = (np.kron(lag >= 0, input_matrix)
                          + np.kron(np.maximum(lag, 0), nilpotent @ input_matrix))
        weighted = input_response * self._state_weights[:, None]
        hessian = input_response.T @ weighted
        hessian[np.diag_indices_from(hessian)] += self._config.r_weight
        gradient = weighted.T @ (free_response - reference).ravel()
        fz_lower, fz_upper = self._force_bounds(mask)
        lower, upper = self._force_constraint_bounds(fz_lower, fz_upper, scale=1.0)
        return CondensedQp(
            hessian=hessian, gradient=gradient,
            constraint_matrix=sparse.kron(sparse.identity(horizon * NUM_CONTACTS),
                                          self._pyramid(self._config.mu), format='csc'),
            lower=lower, upper=upper, state_matrix=state_matrix, input_matrix=input_matrix,
            gravity_offset=gravity_offset, free_response=free_response, reference=reference,
            state=state, state_weights=self._state_weights.copy(),
            force_weight=self._config.r_weight, contact_mask=mask,
            normal_force_lower=fz_lower, normal_force_upper=fz_upper)

    def solve(self, state, contacts, contact_mask, reference, elapsed_s=None):
        """Solve the landing MPC from ``state``; call it at ``rate_hz``.

        state: (12,) [Theta, p, omega (world), p_dot]. contacts: (NUM_CONTACTS, 3) world contact
        points. contact_mask: (NUM_CONTACTS,) or (N, NUM_CONTACTS), booleans or 0/1, True = in
        contact. reference: (12,) set-point or (N, 12) for x_ref(1..N).

        Raises ValueError for NaN/inf or a wrong shape (or a pitch near gimbal lock),
        NoContactError if no contact point is in contact at step 0. A solver failure
        (infeasible, not converged, time limit, solver error) is never raised: the solution is
        then the last good one shifted by the time since it was computed (the sum of the calls'
        elapsed_s: s since the previous call, 1 / rate_hz when None), with success=False,
        from_fallback=True and the reason in ``status``.
        """
        start = time.perf_counter()
        period = 1.0 / self._config.rate_hz
        elapsed_s = period if elapsed_s is None else float(elapsed_s)
        if not (math.isfinite(elapsed_s) and elapsed_s >= 0.0):
            raise ValueError(f'elapsed_s must be a finite time >= 0, not {elapsed_s}')
        state, contacts, mask, reference = self._checked_inputs(state, contacts, contact_mask,
                                                                reference)
        state_matrix, input_matrix, gravity_offset = self._dynamics(state, contacts)
        fz_lower, fz_upper = self._force_bounds(mask)
        self._time_since_good += elapsed_s
        failure, raw, iterations = self._run_osqp(state, state_matrix, input_matrix,
                                                  gravity_offset, reference, fz_lower, fz_upper)
        reference_states = np.vstack([reference[:1], reference])
        if failure is not None:
            return self._fallback(state_matrix, input_matrix, gravity_offset, state, mask,
                                  reference_states, failure, iterations, start)
        violation = self._constraint_violation(raw, fz_lower, fz_upper)
        forces = self._project(raw, fz_lower, fz_upper)
        states = _predict(state_matrix, input_matrix, gravity_offset, state, forces)
        error = (states[1:] - reference).ravel()
        solution = MpcSolution(
            forces=forces.reshape(self._horizon, NUM_CONTACTS, FORCE_DIM),
            predicted_states=states,
            reference_states=reference_states,
            status=STATUS_SOLVED,
            solve_time_s=time.perf_counter() - start,
            iterations=iterations,
            success=True,
            from_fallback=False,
            cost=float(error @ (self._state_weights * error)
                       + self._config.r_weight * forces @ forces),
            max_constraint_violation=violation,
            dt=self.dt)
        self._last_good = solution
        self._time_since_good = 0.0
        self._warm_start_from(solution, self._steps_after(period))
        return solution

    # ----------------------------------------------------------------------------------------
    # Problem construction

    def _checked_inputs(self, state, contacts, contact_mask, reference):
        state = as_state(state)
        contacts = as_contacts(contacts)
        mask = as_contact_mask(contact_mask, self._horizon)
        if not mask[0].any():
            raise NoContactError('no contact point is in contact at the start of the horizon; '
                                 'the landing MPC does not solve in flight')
        reference = np.asarray(reference, dtype=float)
        if reference.shape == (STATE_DIM,):
            reference = np.tile(reference, (self._horizon, 1))
        if reference.shape != (self._horizon, STATE_DIM):
            raise ValueError(f'reference must have shape ({STATE_DIM},) or '
                             f'({self._horizon}, {STATE_DIM}), not {reference.shape}')
        if not np.all(np.isfinite(reference)):
            raise ValueError('reference contains NaN or inf')
        # Roll and yaw are only defined modulo 2 pi: aim for the nearest equivalent angle.
        reference = reference.copy()
        for axis in (ROLL, YAW):
            reference[:, axis] = state[axis] + wrap_angle(reference[:, axis] - state[axis])
        return state, contacts, mask, reference

    def _dynamics(self, state, contacts):
        return self._model.discrete_dynamics(state[ORIENTATION], state[POSITION], contacts,
                                             self.dt)

    @staticmethod
    def _pyramid(mu):
        return np.array([
            [1.0, 0.0, -mu],
            [1.0, 0.0, mu],
            [0.0, 1.0, -mu],
            [0.0, 1.0, mu],
            [0.0, 0.0, 1.0],
        ])

    def _constraint_template(self, mu):
        """Dense constraint matrix with the constant entries, and the fixed sparsity pattern.

        Rows: the dynamics x(k+1) - A x(k) - B' v(k) = g_hat (B' = B force_scale), then the
        pyramid rows of every contact and step. Columns: x(1..N), then v(0..N-1).
        """
        template = np.zeros((self._num_constraints, self._num_variables))
        pattern = np.zeros(template.shape, dtype=bool)
        a_pattern = np.eye(STATE_DIM, dtype=bool)
        a_pattern[ORIENTATION, ANGULAR_VELOCITY] = True
        a_pattern[POSITION, LINEAR_VELOCITY] = np.eye(FORCE_DIM, dtype=bool)
        b_pattern = np.zeros((STATE_DIM, INPUT_DIM), dtype=bool)
        b_pattern[ORIENTATION] = True
        b_pattern[ANGULAR_VELOCITY] = True
        per_contact_diagonal = np.tile(np.eye(FORCE_DIM, dtype=bool), NUM_CONTACTS)
        b_pattern[POSITION] = per_contact_diagonal
        b_pattern[LINEAR_VELOCITY] = per_contact_diagonal
        self._a_pattern, self._b_pattern = a_pattern, b_pattern
        pyramid = np.kron(np.eye(NUM_CONTACTS), self._pyramid(mu))
        for step in range(self._horizon):
            rows = self._state_block(step)
            template[rows, rows] = np.eye(STATE_DIM)
            pattern[rows, rows] = np.eye(STATE_DIM, dtype=bool)
            if step > 0:
                pattern[rows, self._state_block(step - 1)] = a_pattern
            pattern[rows, self._force_block(step)] = b_pattern
            force_rows = slice(self._num_dynamics_rows + step * ROWS_PER_STEP,
                               self._num_dynamics_rows + (step + 1) * ROWS_PER_STEP)
            template[force_rows, self._force_block(step)] = pyramid
            pattern[force_rows, self._force_block(step)] = pyramid != 0.0
        return template, pattern

    def _model_data_indices(self, pattern):
        """Positions in Ax of the -A blocks (N - 1, n_a) and -B' blocks (N, n_b), step by step."""
        position = np.full(pattern.shape, -1)
        position[self._pattern_rows, self._pattern_cols] = np.arange(self._pattern_rows.size)
        a_rows, a_cols = np.nonzero(self._a_pattern)
        b_rows, b_cols = np.nonzero(self._b_pattern)
        a_index = np.array([position[step * STATE_DIM + a_rows, (step - 1) * STATE_DIM + a_cols]
                            for step in range(1, self._horizon)])
        b_index = np.array([position[step * STATE_DIM + b_rows,
                                     self._force_block(step).start + b_cols]
                            for step in range(self._horizon)])
        if np.any(a_index < 0) or np.any(b_index < 0):
            raise RuntimeError('model blocks outside the constraint pattern')  # a bug here
        return a_index, b_index

    def _state_block(self, step):
        return slice(step * STATE_DIM, (step + 1) * STATE_DIM)

    def _force_block(self, step):
        start = self._num_state_vars + step * INPUT_DIM
        return slice(start, start + INPUT_DIM)

    def _constraint_csc(self, data):
        return sparse.csc_matrix((data, self._pattern_rows, self._constraint_indptr),
                                 shape=(self._num_constraints, self._num_variables))

    def _force_bounds(self, mask):
        """Bounds of f_z (N, NUM_CONTACTS): [f_z_min, f_z_max] in contact, [0, 0] otherwise."""
        lower = np.where(mask, self._config.f_z_min, 0.0)
        upper = np.where(mask, self._config.f_z_max, 0.0)
        return lower, upper

    def _force_constraint_bounds(self, fz_lower, fz_upper, scale):
        """l, u of the pyramid rows for forces in units of ``scale`` N."""
        lower = np.empty((self._horizon, NUM_CONTACTS, PYRAMID_ROWS))
        upper = np.empty_like(lower)
        lower[..., :NORMAL_ROW] = (-np.inf, 0.0, -np.inf, 0.0)
        upper[..., :NORMAL_ROW] = (0.0, np.inf, 0.0, np.inf)
        lower[..., NORMAL_ROW] = fz_lower / scale
        upper[..., NORMAL_ROW] = fz_upper / scale
        return lower.ravel(), upper.ravel()

    # ----------------------------------------------------------------------------------------
    # Solving

    def _run_osqp(self, state, state_matrix, input_matrix, gravity_offset, reference,
                  fz_lower, fz_upper):
        """Update and solve; (failure reason or None, forces in N (N * INPUT_DIM,), iterations)."""
        # OSQP's update() rejects l > u (or non-finite data) only with a message on stderr and
        # then solves the previous problem: check here so that cannot pass for a solution.
        if np.any(fz_lower > fz_upper):
            return 'infeasible bounds: a lower bound is above its upper bound', None, 0
        scaled_input = input_matrix * self._force_scale
        if np.any(scaled_input[~self._b_pattern] != 0.0) or np.any(
                state_matrix[~self._a_pattern] != 0.0):
            raise RuntimeError('model matrices outside the QP sparsity pattern')  # a bug here
        if not (np.all(np.isfinite(scaled_input)) and np.all(np.isfinite(state_matrix))):
            return 'non-finite model matrices', None, 0
        constraint_data = self._constant_data.copy()
        constraint_data[self._a_data_index] = -state_matrix[self._a_pattern]
        constraint_data[self._b_data_index] = -scaled_input[self._b_pattern]
        dynamics_rhs = np.tile(gravity_offset, self._horizon)
        dynamics_rhs[:STATE_DIM] += state_matrix @ state
        force_lower, force_upper = self._force_constraint_bounds(fz_lower, fz_upper,
                                                                 self._force_scale)
        gradient = np.concatenate([-self._state_weights * reference.ravel(),
                                   np.zeros(self._horizon * INPUT_DIM)])
        try:
            self._solver.update(
                Ax=constraint_data, q=gradient,
                l=np.concatenate([dynamics_rhs, force_lower]),
                u=np.concatenate([dynamics_rhs, force_upper]))
            result = self._solver.solve(raise_error=False)
        except (osqp.OSQPException, ValueError) as error:
            return f'osqp error {error!r}', None, 0
        iterations = int(result.info.iter)
        if result.info.status_val != osqp.SolverStatus.OSQP_SOLVED:
            return f'osqp: {result.info.status}', None, iterations
        raw = np.array(result.x, dtype=float)
        if raw.shape != (self._num_variables,) or not np.all(np.isfinite(raw)):
            return 'osqp returned a non-finite solution', None, iterations
        self._last_dual = np.array(result.y, dtype=float)
        return None, raw[self._num_state_vars:] * self._force_scale, iterations

    def _warm_start_from(self, solution, shift):
        """Warm start with ``solution`` (and its duals) shifted by ``shift`` whole steps."""
        forces, states = self._shifted(solution, shift)
        primal = np.concatenate([states[1:].ravel(), forces.ravel() / self._force_scale])
        dual = self._last_dual
        dynamics_dual = dual[:self._num_dynamics_rows].reshape(self._horizon, STATE_DIM)
        force_dual = dual[self._num_dynamics_rows:].reshape(self._horizon, ROWS_PER_STEP)
        index = np.minimum(np.arange(self._horizon) + shift, self._horizon - 1)
        self._solver.warm_start(
            x=primal, y=np.concatenate([dynamics_dual[index].ravel(),
                                        force_dual[index].ravel()]))

    def _steps_after(self, elapsed):
        """Whole horizon steps in ``elapsed`` s (rounded down)."""
        return int(math.floor(elapsed / self.dt + _STEP_ROUNDING))

    def _constraint_violation(self, raw, fz_lower, fz_upper):
        forces = raw.reshape(self._horizon, NUM_CONTACTS, FORCE_DIM)
        normal = forces[..., FORCE_Z]
        cone = self._config.mu * normal
        violations = (normal - fz_upper, fz_lower - normal,
                      np.abs(forces[..., FORCE_X]) - cone, np.abs(forces[..., FORCE_Y]) - cone)
        return float(max(0.0, max(v.max() for v in violations)))

    def _project(self, raw, fz_lower, fz_upper):
        """Clip the solver's forces into the bounds and the pyramid (removes the tolerance)."""
        forces = raw.reshape(self._horizon, NUM_CONTACTS, FORCE_DIM).copy()
        forces[..., FORCE_Z] = np.clip(forces[..., FORCE_Z], fz_lower, fz_upper)
        limit = self._config.mu * forces[..., FORCE_Z]
        for axis in (FORCE_X, FORCE_Y):
            forces[..., axis] = np.clip(forces[..., axis], -limit, limit)
        return forces.reshape(self._horizon * INPUT_DIM)

    # ----------------------------------------------------------------------------------------
    # Fault handling

    def _fallback(self, state_matrix, input_matrix, gravity_offset, state, mask,
                  reference_states, reason, iterations, start):
        """The last good solution shifted in time, or gravity compensation if there is none."""
        if self._last_good is not None:
            shift = self._steps_after(self._time_since_good)
            forces, states = self._shifted(self._last_good, shift)
            status = (f'{reason}; returned the last good solution shifted by {shift} '
                      f'step(s)')
        else:
            forces = self._gravity_compensation(mask)
            states = _predict(state_matrix, input_matrix, gravity_offset, state, forces)
            status = f'{reason}; no good solution yet, returned gravity-compensation forces'
        # Next time start from the fallback, not from the failed iterate.
        self._solver.warm_start(
            x=np.concatenate([states[1:].ravel(), forces.ravel() / self._force_scale]),
            y=np.zeros(self._num_constraints))
        return MpcSolution(
            forces=forces, predicted_states=states, reference_states=reference_states,
            status=status, solve_time_s=time.perf_counter() - start, iterations=iterations,
            success=False, from_fallback=True, cost=float('nan'),
            max_constraint_violation=float('nan'), dt=self.dt)

    def _shifted(self, solution, shift):
        """Forces and predicted states of ``solution`` advanced by ``shift`` whole steps.

        Past the end of the horizon the last force and the last predicted state are held.
        """
        force_index = np.minimum(np.arange(self._horizon) + shift, self._horizon - 1)
        state_index = np.minimum(np.arange(self._horizon + 1) + shift, self._horizon)
        return (solution.forces[force_index].copy(),
                solution.predicted_states[state_index].copy())

    def _gravity_compensation(self, contact_mask):
        """Weight shared equally by the contacts in contact, within the configured bounds."""
        count = np.maximum(contact_mask.sum(axis=1, keepdims=True), 1)
        normal = self._model.mass * self._config.gravity / count
        normal = np.clip(normal, self._config.f_z_min, self._config.f_z_max)
        forces = np.zeros((self._horizon, NUM_CONTACTS, FORCE_DIM))
        forces[..., FORCE_Z] = np.where(contact_mask, normal, 0.0)
        return forces


def _predict(state_matrix, input_matrix, gravity_offset, state, forces):
    """States x(0..N) (N + 1, 12) of the recursion x(k+1) = A x(k) + B f(k) + g_hat."""
    forces = np.asarray(forces, dtype=float).reshape(-1, INPUT_DIM)
    states = np.empty((forces.shape[0] + 1, STATE_DIM))
    states[0] = state
    for step, force in enumerate(forces):
        states[step + 1] = state_matrix @ states[step] + input_matrix @ force + gravity_offset
    return states
