"""The landing MPC's QP, eq. (20)-(21), in condensed form, solved with OSQP.

    min_f  sum_{k=0}^{N-1} ||x(k+1) - x_ref(k+1)||^2_Q + ||f(k)||^2_R
    s.t.   x(k+1) = A x(k) + B f(k) + g_hat,  x(0) = measured state,
           |f_x| <= mu f_z,  |f_y| <= mu f_z,  f_z_min <= f_z <= f_z_max   (in contact),
           f = 0                                                          (not in contact).

Condensed form: the dynamics are substituted, X = X_free + S_u U, so the decision variables are
the N * NUM_CONTACTS * 3 = 180 forces only and the constraints are the 5 rows per contact and
step of the friction pyramid and the normal-force bounds. Why condensed rather than sparse (states
as variables, 180 more variables and 180 equality rows): the model is LTI over the horizon and A
is nilpotent-plus-identity, so S_u is cheap to form (A^k = I + k (A - I)); the Hessian is dense
(180 x 180) but the whole KKT system stays small, and the constraint matrix is constant: it
depends only on mu, so the sparsity pattern is fixed once at set-up and every solve updates only
``Px`` (the dense upper triangle), ``q``, ``l`` and ``u``. A contact out of contact gets the
bounds 0 <= f_z <= 0, which with the pyramid rows forces f_x = f_y = 0 without changing the
pattern.

Output forces are the forces of the ground on the robot, world frame, in the contact order of
``humanoid_description.joints.CONTACT_NAMES``.
"""

import dataclasses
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
ROWS_PER_STEP = NUM_CONTACTS * PYRAMID_ROWS

STATUS_SOLVED = 'solved'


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
    cost: the objective of eq. (20) along predicted_states and forces.
    max_constraint_violation: N, of OSQP's raw solution before the projection onto the
        constraints (the solver stops at a tolerance; the forces returned satisfy the
        constraints to round-off).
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
    """The condensed QP of one solve: min 1/2 U^T P U + q^T U s.t. l <= C U <= u.

    hessian: dense symmetric (n, n), P. gradient: (n,), q. constraint_matrix: sparse (m, n), C.
    lower, upper: (m,). free_response: (N, 12), the states x(1..N) with zero forces.
    input_response: (N * 12, n), S_u, so that X = free_response.ravel() + S_u U.
    reference: (N, 12), x_ref(1..N) after angle unwrapping. state: (12,), x(0).
    contact_mask: (N, NUM_CONTACTS) booleans. normal_force_lower, normal_force_upper:
    (N, NUM_CONTACTS), the bounds of f_z (N).
    """

    hessian: np.ndarray
    gradient: np.ndarray
    constraint_matrix: sparse.csc_matrix
    lower: np.ndarray
    upper: np.ndarray
    free_response: np.ndarray
    input_response: np.ndarray
    reference: np.ndarray
    state: np.ndarray
    contact_mask: np.ndarray
    normal_force_lower: np.ndarray
    normal_force_upper: np.ndarray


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
        self._state_weights = np.tile(np.asarray(config.q_diag), self._horizon)
        # Step-difference matrices of the condensed dynamics: S_u block (i, j) = B + (i - j) C
        # for j <= i, with C = (A - I) B, because A^k = I + k (A - I).
        steps = np.arange(self._horizon)
        lag = steps[:, None] - steps[None, :]
        self._lower_ones = (lag >= 0).astype(float)
        self._lag = np.where(lag >= 0, lag, 0).astype(float)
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
        placeholder = np.eye(self._num_variables)
        self._solver.setup(self._upper_triangle_csc(placeholder),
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
        """The condensed QP of eq. (20)-(21) for these inputs (validated; see solve())."""
        state, contacts, mask, reference = self._checked_inputs(state, contacts, contact_mask,
                                                                reference)
        return self._build_qp(state, contacts, mask, reference)

    def solve(self, state, contacts, contact_mask, reference):
        """Solve the landing MPC from ``state``.

        state: (12,) [Theta, p, omega (world), p_dot]. contacts: (NUM_CONTACTS, 3) world contact
        points. contact_mask: (NUM_CONTACTS,) or (N, NUM_CONTACTS), booleans or 0/1, True = in
        contact. reference: (12,) set-point or (N, 12) for x_ref(1..N).

        Raises ValueError for NaN/inf or a wrong shape, NoContactError if no contact point is in
        contact at step 0. A solver failure (infeasible, not converged, time limit, error) is
        never raised: the solution is then the last good one shifted in time, with
        success=False, from_fallback=True and the reason in ``status``.
        """
        start = time.perf_counter()
        state, contacts, mask, reference = self._checked_inputs(state, contacts, contact_mask,
                                                                reference)
        qp = self._build_qp(state, contacts, mask, reference)
        self._calls_since_good += 1
        fz_lower, fz_upper = qp.normal_force_lower, qp.normal_force_upper
        failure, raw, iterations = self._run_osqp(qp)
        if failure is None:
            violation = self._constraint_violation(raw, fz_lower, fz_upper)
            forces = self._project(raw, fz_lower, fz_upper)
            states = self._predict(qp, forces)
            solution = MpcSolution(
                forces=forces.reshape(self._horizon, NUM_CONTACTS, FORCE_DIM),
                predicted_states=states,
                reference_states=np.vstack([qp.reference[:1], qp.reference]),
                status=STATUS_SOLVED,
                solve_time_s=time.perf_counter() - start,
                iterations=iterations,
                success=True,
                from_fallback=False,
                cost=self._cost(qp, states, forces),
                max_constraint_violation=violation,
                dt=self.dt)
            self._last_good = solution
            self._calls_since_good = 0
            self._warm_start_from(solution)
            return solution
        return self._fallback(qp, failure, iterations, start)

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
        a_disc, b_disc, g_hat = self._model.discrete_dynamics(
            state[ORIENTATION], state[POSITION], contacts, self.dt)
        nilpotent = a_disc - np.eye(STATE_DIM)
        lagged_b = nilpotent @ b_disc
        input_response = (np.kron(self._lower_ones, b_disc) + np.kron(self._lag, lagged_b))
        steps = np.arange(1, self._horizon + 1)[:, None]
        # x(k) = A^k x0 + sum_{m<k} A^m g = x0 + k N x0 + k g + k (k - 1) / 2 N g.
        free_response = (state + steps * (nilpotent @ state) + steps * g_hat
                         + 0.5 * steps * (steps - 1) * (nilpotent @ g_hat))
        weighted = input_response * self._state_weights[:, None]
        hessian = input_response.T @ weighted
        hessian[np.diag_indices_from(hessian)] += self._config.r_weight
        error = (free_response - reference).ravel()
        gradient = weighted.T @ error
        fz_lower, fz_upper = self._force_bounds(mask)
        lower, upper = self._constraint_bounds(fz_lower, fz_upper)
        return CondensedQp(hessian=hessian, gradient=gradient,
                           constraint_matrix=self._constraint_matrix, lower=lower, upper=upper,
                           free_response=free_response, input_response=input_response,
                           reference=reference, state=state, contact_mask=mask,
                           normal_force_lower=fz_lower, normal_force_upper=fz_upper)

    def _force_bounds(self, mask):
        """Bounds of f_z (N, NUM_CONTACTS): [f_z_min, f_z_max] in contact, [0, 0] otherwise."""
        lower = np.where(mask, self._config.f_z_min, 0.0)
        upper = np.where(mask, self._config.f_z_max, 0.0)
        return lower, upper

    def _constraint_bounds(self, fz_lower, fz_upper):
        lower = np.empty((self._horizon, NUM_CONTACTS, PYRAMID_ROWS))
        upper = np.empty_like(lower)
        lower[..., :4] = (-np.inf, 0.0, -np.inf, 0.0)
        upper[..., :4] = (0.0, np.inf, 0.0, np.inf)
        lower[..., 4] = fz_lower
        upper[..., 4] = fz_upper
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
        column_counts = np.arange(1, size + 1)
        indptr = np.concatenate([[0], np.cumsum(column_counts)])
        return sparse.csc_matrix((data, self._hessian_rows, indptr), shape=(size, size))

    # ----------------------------------------------------------------------------------------
    # Solving

    def _run_osqp(self, qp):
        """Update and solve; (failure reason or None, raw solution, iterations)."""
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

    def _warm_start_from(self, solution):
        """Warm start with ``solution`` shifted by the time until the next solve."""
        shift = self._steps_per_call()
        forces = solution.forces.reshape(self._horizon, INPUT_DIM)
        shifted = forces[np.minimum(np.arange(self._horizon) + shift, self._horizon - 1)]
        self._solver.warm_start(x=shifted.ravel())

    def _steps_per_call(self):
        return max(1, int(round(1.0 / (self._config.rate_hz * self.dt))))

    def _constraint_violation(self, raw, fz_lower, fz_upper):
        forces = raw.reshape(self._horizon, NUM_CONTACTS, FORCE_DIM)
        normal = forces[..., FORCE_Z]
        cone = self._config.mu * normal
        violations = [normal - fz_upper, fz_lower - normal,
                      np.abs(forces[..., FORCE_X]) - cone, np.abs(forces[..., FORCE_Y]) - cone]
        return float(max(0.0, max(v.max() for v in violations)))

    def _project(self, raw, fz_lower, fz_upper):
        """Clip the solver's forces into the bounds and the pyramid (removes the tolerance)."""
        forces = raw.reshape(self._horizon, NUM_CONTACTS, FORCE_DIM).copy()
        forces[..., FORCE_Z] = np.clip(forces[..., FORCE_Z], fz_lower, fz_upper)
        limit = self._config.mu * forces[..., FORCE_Z]
        for axis in (FORCE_X, FORCE_Y):
            forces[..., axis] = np.clip(forces[..., axis], -limit, limit)
        return forces.reshape(self._num_variables)

    def _predict(self, qp, forces):
        states = qp.free_response.ravel() + qp.input_response @ forces
        return np.vstack([qp.state, states.reshape(self._horizon, STATE_DIM)])

    def _cost(self, qp, states, forces):
        error = (states[1:] - qp.reference).ravel()
        return float(error @ (self._state_weights * error)
                     + self._config.r_weight * forces @ forces)

    # ----------------------------------------------------------------------------------------
    # Fault handling

    def _fallback(self, qp, reason, iterations, start):
        """The last good solution shifted in time, or gravity compensation if there is none."""
        reference_states = np.vstack([qp.reference[:1], qp.reference])
        if self._last_good is not None:
            shift = self._calls_since_good * self._steps_per_call()
            forces, states = self._shifted(self._last_good, shift)
            status = (f'{reason}; returned the last good solution shifted by {shift} '
                      f'step(s)')
        else:
            forces = self._gravity_compensation(qp.contact_mask)
            states = self._predict(qp, forces.ravel())
            forces = forces.reshape(self._horizon, NUM_CONTACTS, FORCE_DIM)
            status = f'{reason}; no good solution yet, returned gravity-compensation forces'
        # Next time start from the fallback, not from the failed iterate.
        self._solver.warm_start(x=forces.ravel(), y=np.zeros(self._num_constraints))
        return MpcSolution(
            forces=forces, predicted_states=states, reference_states=reference_states,
            status=status, solve_time_s=time.perf_counter() - start, iterations=iterations,
            success=False, from_fallback=True, cost=float('nan'),
            max_constraint_violation=float('nan'), dt=self.dt)

    def _shifted(self, solution, shift):
        """Forces and predicted states of ``solution`` advanced by ``shift`` steps.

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
