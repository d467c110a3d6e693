"""The landing MPC's QP, eq. (20)-(21), in condensed form, solved with OSQP.

    min_f  sum_{k=0}^{N-1} ||x(k+1) - x_ref(k+1)||^2_Q + ||f(k)||^2_R
    s.t.   x(k+1) = A x(k) + B f(k) + g_hat,  x(0) = measured state,
           |f_x| <= mu f_z,  |f_y| <= mu f_z,  f_z_min <= f_z <= f_z_max   (in contact),
           f = 0                                                          (not in contact).

Condensed form: the dynamics are substituted, X = X_free + S_u U, so the decision variables are
the N * NUM_CONTACTS * 3 = 180 forces only and the constraints are the 5 rows per contact and
step of the friction pyramid and the normal-force bounds. The model is LTI over the horizon (the
paper's choice: linearised at the current state) and A - I is nilpotent, A^k = I + k (A - I), so
the block (i, j) of S_u is B + (i - j) C with C = (A - I) B. The Hessian S_u^T Q S_u + R is
therefore a sum of four 12 x 12 matrices times fixed (N, N) coefficient tables, and the gradient
a pair of reverse cumulative sums: no 180 x 180 product, which matters because OpenBLAS
multi-threads those and stalls badly on a loaded machine.

OSQP is set up once. The constraint matrix depends only on mu, so it never changes; a contact
out of contact gets 0 <= f_z <= 0, which with the pyramid rows forces f_x = f_y = 0 without a
change of pattern. The dense Hessian is stored as its full upper triangle, so every solve is
``update(Px=..., q=..., l=..., u=...)``, warm-started with the previous solution shifted in time.

Output forces are the forces of the ground on the robot, world frame, in the contact order of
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
    FORCE_DIM,
    INPUT_DIM,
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
    predicted_states: (N + 1, 12), row 0 the state the MPC started from.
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
    """The condensed QP of one solve: min 1/2 U^T P U + q^T U s.t. l <= G U <= u.

    hessian: dense symmetric (n, n), P. gradient: (n,), q. constraint_matrix: sparse (m, n), G.
    lower, upper: (m,). state_matrix, input_matrix, gravity_offset: A (12, 12), B (12, 12 n_c),
    g_hat (12,) of x(k+1) = A x(k) + B f(k) + g_hat. free_response: (N, 12), x(1..N) with zero
    forces. reference: (N, 12), x_ref(1..N) after angle unwrapping. state: (12,), x(0).
    state_weights: (N * 12,), the diagonal of Q stacked over the horizon. force_weight: R.
    contact_mask: (N, NUM_CONTACTS) booleans. normal_force_lower, normal_force_upper:
    (N, NUM_CONTACTS), the bounds of f_z, N.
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

    def input_response(self):
        """S_u (N * 12, N * INPUT_DIM): X(1..N) = free_response.ravel() + S_u U (dense)."""
        lag = np.subtract.outer(np.arange(self.horizon), np.arange(self.horizon))
        lagged_input = (self.state_matrix - np.eye(STATE_DIM)) @ self.input_matrix
        return (np.kron(lag >= 0, self.input_matrix)
                + np.kron(np.maximum(lag, 0), lagged_input))

    def predict(self, forces):
        """States x(0..N) (N + 1, 12) under forces (N * INPUT_DIM,) by the model's recursion."""
        forces = np.asarray(forces, dtype=float).reshape(self.horizon, INPUT_DIM)
        states = np.empty((self.horizon + 1, STATE_DIM))
        states[0] = self.state
        for step in range(self.horizon):
            states[step + 1] = (self.state_matrix @ states[step]
                                + self.input_matrix @ forces[step] + self.gravity_offset)
        return states

    def cost(self, forces, states=None):
        """The objective of eq. (20) under ``forces`` (states: their prediction, if known)."""
        forces = np.asarray(forces, dtype=float).ravel()
        states = self.predict(forces) if states is None else states
        error = (states[1:] - self.reference).ravel()
        return float(error @ (self.state_weights * error) + self.force_weight * forces @ forces)


class LandingMpc:
    """Landing MPC on the lumped-mass model; OSQP set up once, updated and warm-started."""

    def __init__(self, config):
        """Build the model and set up OSQP with the fixed sparsity pattern of the QP."""
        if not isinstance(config, MpcConfig):
            raise TypeError(f'config must be an MpcConfig, not {type(config).__name__}')
        self._config = config
        self._model = LumpedMassModel(config.mass, config.body_inertia_matrix(),
                                      gravity=config.gravity,
                                      discretisation=config.discretisation)
        self._horizon = config.horizon
        self._num_variables = self._horizon * INPUT_DIM
        self._num_constraints = self._horizon * ROWS_PER_STEP
        self._step_weights = np.asarray(config.q_diag, dtype=float)
        self._hessian_coefficients = _hessian_coefficients(self._horizon)
        # Upper triangle of the dense Hessian in CSC order (column by column, rows 0..col):
        # tril_indices gives (row r, col c <= r) row-major, i.e. the transpose in CSC order.
        lower_rows, lower_cols = np.tril_indices(self._num_variables)
        self._hessian_rows, self._hessian_cols = lower_cols, lower_rows
        self._constraint_matrix = self._build_constraint_matrix(config.mu)
        self._solver = osqp.OSQP()
        settings = dict(verbose=False, eps_abs=config.osqp_eps_abs,
                        eps_rel=config.osqp_eps_rel, max_iter=config.osqp_max_iter,
                        polishing=config.osqp_polishing, warm_starting=True)
        if config.osqp_time_limit_s > 0.0:
            settings['time_limit'] = config.osqp_time_limit_s
        self._solver.setup(self._upper_triangle_csc(np.eye(self._num_variables)),
                           np.zeros(self._num_variables), self._constraint_matrix,
                           np.zeros(self._num_constraints), np.zeros(self._num_constraints),
                           **settings)
        self._last_good = None
        self._calls_since_good = 0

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

    def reset(self):
        """Forget the last good solution and the warm start (call at every new touchdown)."""
        self._last_good = None
        self._calls_since_good = 0
        self._solver.warm_start(x=np.zeros(self._num_variables),
                                y=np.zeros(self._num_constraints))

    def build_qp(self, state, contacts, contact_mask, reference):
        """The condensed QP of eq. (20)-(21) for these inputs (validated as in solve())."""
        return self._build_qp(*self._checked_inputs(state, contacts, contact_mask, reference))

    def solve(self, state, contacts, contact_mask, reference):
        """Solve the landing MPC from ``state``; call it at ``rate_hz``.

        state: (12,) [Theta, p, omega (world), p_dot]. contacts: (NUM_CONTACTS, 3) world contact
        points. contact_mask: (NUM_CONTACTS,) or (N, NUM_CONTACTS), booleans or 0/1, True = in
        contact. reference: (12,) set-point or (N, 12) for x_ref(1..N).

        Raises ValueError for NaN/inf or a wrong shape (or a pitch near gimbal lock),
        NoContactError if no contact point is in contact at step 0. A solver failure
        (infeasible, not converged, time limit, solver error) is never raised: the solution is
        then the last good one shifted by the time since it was computed (one call = 1 / rate_hz),
        with success=False, from_fallback=True and the reason in ``status``.
        """
        start = time.perf_counter()
        qp = self._build_qp(*self._checked_inputs(state, contacts, contact_mask, reference))
        self._calls_since_good += 1
        failure, raw, iterations = self._run_osqp(qp)
        if failure is not None:
            return self._fallback(qp, failure, iterations, start)
        violation = self._constraint_violation(raw, qp)
        forces = self._project(raw, qp)
        states = qp.predict(forces)
        solution = MpcSolution(
            forces=forces.reshape(self._horizon, NUM_CONTACTS, FORCE_DIM),
            predicted_states=states,
            reference_states=np.vstack([qp.reference[:1], qp.reference]),
            status=STATUS_SOLVED,
            solve_time_s=time.perf_counter() - start,
            iterations=iterations,
            success=True,
            from_fallback=False,
            cost=qp.cost(forces, states),
            max_constraint_violation=violation,
            dt=self.dt)
        self._last_good = solution
        self._calls_since_good = 0
        shifted_forces, _ = self._shifted(solution, self._steps_after(1))
        self._solver.warm_start(x=shifted_forces.ravel())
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

    def _build_qp(self, state, contacts, mask, reference):
        state_matrix, input_matrix, gravity_offset = self._model.discrete_dynamics(
            state[ORIENTATION], state[POSITION], contacts, self.dt)
        nilpotent = state_matrix - np.eye(STATE_DIM)
        lagged_input = nilpotent @ input_matrix
        steps = np.arange(1, self._horizon + 1)[:, None]
        # x(k) = A^k x0 + sum_{m<k} A^m g = x0 + k N x0 + k g + k (k - 1) / 2 N g.
        free_response = (state + steps * (nilpotent @ state) + steps * gravity_offset
                         + 0.5 * steps * (steps - 1) * (nilpotent @ gravity_offset))
        hessian = self._condensed_hessian(input_matrix, lagged_input)
        gradient = self._condensed_gradient(input_matrix, lagged_input,
                                            free_response - reference)
        fz_lower, fz_upper = self._force_bounds(mask)
        lower, upper = self._constraint_bounds(fz_lower, fz_upper)
        return CondensedQp(
            hessian=hessian, gradient=gradient, constraint_matrix=self._constraint_matrix,
            lower=lower, upper=upper, state_matrix=state_matrix, input_matrix=input_matrix,
            gravity_offset=gravity_offset, free_response=free_response, reference=reference,
            state=state, state_weights=np.tile(self._step_weights, self._horizon),
            force_weight=self._config.r_weight, contact_mask=mask,
            normal_force_lower=fz_lower, normal_force_upper=fz_upper)

    def _condensed_hessian(self, input_matrix, lagged_input):
        """S_u^T Q S_u + R from the four 12 x 12 products (see _hessian_coefficients)."""
        weighted_input = input_matrix.T * self._step_weights
        weighted_lagged = lagged_input.T * self._step_weights
        products = np.stack([weighted_input @ input_matrix, weighted_input @ lagged_input,
                             weighted_lagged @ input_matrix, weighted_lagged @ lagged_input])
        blocks = np.tensordot(self._hessian_coefficients, products, axes=([0], [0]))
        hessian = blocks.transpose(0, 2, 1, 3).reshape(self._num_variables,
                                                       self._num_variables)
        hessian[np.diag_indices_from(hessian)] += self._config.r_weight
        return hessian

    def _condensed_gradient(self, input_matrix, lagged_input, free_error):
        """S_u^T Q (X_free - X_ref): q_j = B^T s0_j + C^T s1_j with reverse cumulative sums.

        s0_j = sum_{i >= j} Q e_i and s1_j = sum_{i >= j} (i - j) Q e_i.
        """
        weighted = free_error * self._step_weights
        index = np.arange(self._horizon)[:, None]
        tail_sum = np.cumsum(weighted[::-1], axis=0)[::-1]
        tail_moment = np.cumsum((index * weighted)[::-1], axis=0)[::-1]
        lagged_sum = tail_moment - index * tail_sum
        return (tail_sum @ input_matrix + lagged_sum @ lagged_input).ravel()

    def _force_bounds(self, mask):
        """Bounds of f_z (N, NUM_CONTACTS): [f_z_min, f_z_max] in contact, [0, 0] otherwise."""
        lower = np.where(mask, self._config.f_z_min, 0.0)
        upper = np.where(mask, self._config.f_z_max, 0.0)
        return lower, upper

    def _constraint_bounds(self, fz_lower, fz_upper):
        lower = np.empty((self._horizon, NUM_CONTACTS, PYRAMID_ROWS))
        upper = np.empty_like(lower)
        lower[..., :NORMAL_ROW] = (-np.inf, 0.0, -np.inf, 0.0)
        upper[..., :NORMAL_ROW] = (0.0, np.inf, 0.0, np.inf)
        lower[..., NORMAL_ROW] = fz_lower
        upper[..., NORMAL_ROW] = fz_upper
        return lower.ravel(), upper.ravel()

    def _build_constraint_matrix(self, mu):
        pyramid = np.array([
            [1.0, 0.0, -mu],
            [1.0, 0.0, mu],
            [0.0, 1.0, -mu],
            [0.0, 1.0, mu],
            [0.0, 0.0, 1.0],
        ])
        return sparse.kron(sparse.identity(self._horizon * NUM_CONTACTS), pyramid,
                           format='csc')

    def _upper_triangle_csc(self, symmetric):
        """Dense upper triangle as CSC with every entry stored, so the pattern never changes."""
        size = self._num_variables
        data = symmetric[self._hessian_rows, self._hessian_cols]
        indptr = np.concatenate([[0], np.cumsum(np.arange(1, size + 1))])
        return sparse.csc_matrix((data, self._hessian_rows, indptr), shape=(size, size))

    # ----------------------------------------------------------------------------------------
    # Solving

    def _run_osqp(self, qp):
        """Update and solve; (failure reason or None, raw solution, iterations)."""
        # OSQP's update() rejects l > u (or non-finite data) only with a message on stderr and
        # then solves the previous problem: check here so that cannot pass for a solution.
        if np.any(qp.lower > qp.upper):
            return 'infeasible bounds: a lower bound is above its upper bound', None, 0
        if not (np.all(np.isfinite(qp.hessian)) and np.all(np.isfinite(qp.gradient))):
            return 'non-finite QP data', None, 0
        try:
            self._solver.update(Px=qp.hessian[self._hessian_rows, self._hessian_cols],
                                q=qp.gradient, l=qp.lower, u=qp.upper)
            result = self._solver.solve(raise_error=False)
        except (osqp.OSQPException, ValueError) as error:
            return f'osqp error {error!r}', None, 0
        iterations = int(result.info.iter)
        if result.info.status_val != osqp.SolverStatus.OSQP_SOLVED:
            return f'osqp: {result.info.status}', None, iterations
        raw = np.array(result.x, dtype=float)
        if raw.shape != (self._num_variables,) or not np.all(np.isfinite(raw)):
            return 'osqp returned a non-finite solution', None, iterations
        return None, raw, iterations

    def _steps_after(self, calls):
        """Whole horizon steps elapsed after ``calls`` calls at rate_hz (rounded down)."""
        elapsed = calls / self._config.rate_hz
        return int(math.floor(elapsed / self.dt + _STEP_ROUNDING))

    def _constraint_violation(self, raw, qp):
        forces = raw.reshape(self._horizon, NUM_CONTACTS, FORCE_DIM)
        normal = forces[..., FORCE_Z]
        cone = self._config.mu * normal
        violations = (normal - qp.normal_force_upper, qp.normal_force_lower - normal,
                      np.abs(forces[..., FORCE_X]) - cone, np.abs(forces[..., FORCE_Y]) - cone)
        return float(max(0.0, max(v.max() for v in violations)))

    def _project(self, raw, qp):
        """Clip the solver's forces into the bounds and the pyramid (removes the tolerance)."""
        forces = raw.reshape(self._horizon, NUM_CONTACTS, FORCE_DIM).copy()
        forces[..., FORCE_Z] = np.clip(forces[..., FORCE_Z], qp.normal_force_lower,
                                       qp.normal_force_upper)
        limit = self._config.mu * forces[..., FORCE_Z]
        for axis in (FORCE_X, FORCE_Y):
            forces[..., axis] = np.clip(forces[..., axis], -limit, limit)
        return forces.reshape(self._num_variables)

    # ----------------------------------------------------------------------------------------
    # Fault handling

    def _fallback(self, qp, reason, iterations, start):
        """The last good solution shifted in time, or gravity compensation if there is none."""
        if self._last_good is not None:
            shift = self._steps_after(self._calls_since_good)
            forces, states = self._shifted(self._last_good, shift)
            status = (f'{reason}; returned the last good solution shifted by {shift} '
                      f'step(s)')
        else:
            forces = self._gravity_compensation(qp.contact_mask)
            states = qp.predict(forces.ravel())
            status = f'{reason}; no good solution yet, returned gravity-compensation forces'
        # Next time start from the fallback, not from the failed iterate.
        self._solver.warm_start(x=forces.ravel(), y=np.zeros(self._num_constraints))
        return MpcSolution(
            forces=forces, predicted_states=states,
            reference_states=np.vstack([qp.reference[:1], qp.reference]),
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


def _hessian_coefficients(horizon):
    """Coefficient tables (4, N, N) of the condensed Hessian's block (j, l).

    With S_u block (i, j) = B + (i - j) C for i >= j, block (j, l) of S_u^T Q S_u is
    sum_{i >= max(j, l)} (B + (i - j) C)^T Q (B + (i - l) C), i.e. the four products
    B^T Q B, B^T Q C, C^T Q B, C^T Q C times sum 1, sum (i - l), sum (i - j),
    sum (i - j)(i - l) over i = max(j, l) .. N - 1.
    """
    coefficients = np.zeros((4, horizon, horizon))
    for row in range(horizon):
        for col in range(horizon):
            later = np.arange(max(row, col), horizon)
            coefficients[0, row, col] = later.size
            coefficients[1, row, col] = np.sum(later - col)
            coefficients[2, row, col] = np.sum(later - row)
            coefficients[3, row, col] = np.sum((later - row) * (later - col))
    return coefficients
