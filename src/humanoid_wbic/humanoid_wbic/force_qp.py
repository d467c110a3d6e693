"""The WBIC's reaction-force QP (Kim et al. 2019, eq. (12)-(14); docs/control_equations.md).

    min  δ_fᵀ Q₁ δ_f + δ_fbᵀ Q₂ δ_fb
    s.t. S_fb (A q̈ + b + g) = S_fb J_cᵀ f_r,   q̈ = q̈^cmd + [δ_fb; 0],   f_r = f_r^ref + δ_f,
         f_r in the friction pyramid |f_x|, |f_y| <= μ f_z,  f_z_min <= f_z <= f_z_max.

The six equalities are eliminated: with A_fb = S_fb A S_fbᵀ (6 x 6, positive definite) and
r = S_fb (A q̈^cmd + b + g − J_cᵀ f^ref),

    δ_fb = A_fb⁻¹ (S_fb J_cᵀ δ_f − r) = G δ_f − d,

so the floating-base dynamics hold exactly (to round-off) whatever the QP's accuracy, and the QP
is in δ_f alone (3 n_c <= 12 variables, 6 n_c inequalities):

    min ½ δ_fᵀ H δ_f + gᵀ δ_f,  H = 2 (Q₁ + Gᵀ Q₂ G),  g = −2 Gᵀ Q₂ d.

Joint torque limits (optional; not in Kim et al.): the joint torques are affine in δ_f too,

    τ_j = S_j (A q̈ + b + g − J_cᵀ f_r) = τ_nom − A_jb d + (A_jb G − S_j J_cᵀ) δ_f,

(A_jb = S_j A S_fbᵀ, τ_nom the torques at δ_f = 0, δ_fb = 0), so τ_lo <= τ_j <= τ_hi are 2 n_j
more rows. Where the actuators cannot give what the tasks ask, the QP then moves the forces
(and through them the floating-base acceleration, at the Q₂ cost) to a set they can give,
instead of the sim clipping one joint and the body doing something no one computed.

If no δ_f meets them (the joint accelerations alone exceed a limit: an arm asked to swing
faster than its motor can), the joint accelerations give way too: q̈_j = q̈_j^cmd + δ_j with
the floating-base rows A_bb δ_fb + A_bj δ_j = S_fb J_cᵀ δ_f − r, so

    δ_fb = G δ_f − K δ_j − d,   K = A_bb⁻¹ A_bj,
    τ_j = τ_nom − A_jb d + (A_jb G − S_j J_cᵀ) δ_f + (A_jj − A_jb K) δ_j,

and the cost gains w ‖diag(A_jj) δ_j‖² (the torque the relaxed accelerations stand for, w
``relaxation_weight``), Q₂ then weighing only the forces' part of δ_fb, G δ_f − d (the base's
reaction to the given-up accelerations is part of what w prices). Any torque is reachable
through δ_j, so the rows always hold; w large keeps δ_j at what the forces cannot do. Without
a weight (None) the rows are dropped instead and the solve is the cone-only QP (the command
then leaves the actuators' interval and the sim clips it). ``last_torque_bounds_met`` is
False in both cases, ``last_relaxed`` True in the first.

Solve: first the unconstrained minimiser (a Cholesky solve); if it meets every row it is the
optimum (convex QP) and we are done - the common case when f^ref is feasible. Otherwise OSQP,
set up once per (contact count, torque rows) with a dense constraint pattern (at most 56 x 12)
and a dense upper-triangular P pattern, then only updated (values, q, u) and warm-started.
Contact forces are world-frame vectors (LOCAL_WORLD_ALIGNED Jacobians), ground normal +z.
"""
import numpy as np
import osqp
import scipy.sparse as sp
from scipy.linalg import lapack


class QpError(RuntimeError):
    """The reaction-force QP has no acceptable solution."""


def cone_matrix(num_contacts, mu):
    """C (6 nc x 3 nc) with C f <= u the pyramid and the f_z bounds, rows per contact:
    f_x − μ f_z, −f_x − μ f_z, f_y − μ f_z, −f_y − μ f_z, −f_z, f_z."""
    block = np.array([[1.0, 0.0, -mu], [-1.0, 0.0, -mu], [0.0, 1.0, -mu], [0.0, -1.0, -mu],
                      [0.0, 0.0, -1.0], [0.0, 0.0, 1.0]])
    return np.kron(np.eye(num_contacts), block)


def cone_bounds(num_contacts, fz_min, fz_max):
    """u (6 nc) of C f <= u."""
    return np.tile([0.0, 0.0, 0.0, 0.0, -fz_min, fz_max], num_contacts)


class ReactionForceQp:
    """The QP above. mu > 0; 0 <= fz_min < fz_max (N per contact point)."""

    def __init__(self, mu, fz_min=0.0, fz_max=1000.0, tolerance=1e-6, osqp_eps=1e-7,
                 osqp_max_iter=4000):
        if not mu > 0.0:
            raise ValueError(f'mu must be > 0, not {mu}')
        if not 0.0 <= fz_min < fz_max:
            raise ValueError(f'need 0 <= fz_min < fz_max, got {fz_min}, {fz_max}')
        self.mu, self.fz_min, self.fz_max = float(mu), float(fz_min), float(fz_max)
        self.tolerance = float(tolerance)
        self.osqp_settings = dict(eps_abs=osqp_eps, eps_rel=osqp_eps, max_iter=osqp_max_iter,
                                  polishing=True, verbose=False, warm_starting=True)
        self._solvers = {}
        self._cones = {}
        self.last_used_osqp = False
        self.last_iterations = 0
        self.last_torque_bounds_met = True
        self.last_relaxed = False

    def solve(self, mass_fb, jc_fb_t, residual, f_ref, q1, q2, torque=None,
              relaxation=None):
        """Return (f_r, δ_f, δ_fb, δ_j) (δ_j zeros unless the joint accelerations gave way).

        mass_fb: A_fb (6 x 6); jc_fb_t: S_fb J_cᵀ (6 x 3nc); residual: r (6);
        f_ref (3nc); q1 (3nc) and q2 (6): diagonals of Q₁, Q₂ (> 0).
        torque: optional (A_jb (n_j x 6), S_j J_cᵀ (n_j x 3nc), τ_nom, τ_lo, τ_hi) for the
        joint torque rows (module docstring).
        relaxation: optional (A_jj (n_j x n_j), w > 0): the joint accelerations give way
        where no force meets the torque rows (module docstring); None: the rows are dropped.
        Raises QpError when the cone cannot be met (OSQP not solved or the solution outside
        the cone by more than 1e-3 N).
        """
        nf = jc_fb_t.shape[1]
        chol, info = lapack.dpotrf(mass_fb, lower=1)
        if info != 0:
            raise QpError(f'floating-base mass matrix not positive definite (info {info})')
        g_mat = lapack.dpotrs(chol, jc_fb_t, lower=1)[0]
        d_vec = lapack.dpotrs(chol, residual, lower=1)[0]
        self.last_used_osqp = False
        self.last_iterations = 0
        self.last_torque_bounds_met = True
        self.last_relaxed = False
        n_joints = 0 if torque is None else len(torque[2])
        no_relaxation = np.zeros(n_joints)
        if nf == 0:
            return np.zeros(0), np.zeros(0), -d_vec, no_relaxation
        q2g = q2[:, None] * g_mat
        hess = 2.0 * (np.diag(q1) + g_mat.T @ q2g)
        grad = -2.0 * (q2g.T @ d_vec)
        num_contacts = nf // 3
        cone = self._cone(num_contacts)
        cone_upper = self._cones[num_contacts][1] - cone @ f_ref
        rows, upper = cone, cone_upper
        if torque is not None:
            mass_jb, jc_j_t, tau_nominal, tau_lower, tau_upper = torque
            torque_map = mass_jb @ g_mat - jc_j_t
            tau_base = tau_nominal - mass_jb @ d_vec
            rows = np.vstack([cone, torque_map, -torque_map])
            upper = np.concatenate([cone_upper, tau_upper - tau_base, tau_base - tau_lower])
        chol_h, info = lapack.dpotrf(hess, lower=1)
        if info != 0:
            raise QpError('QP Hessian not positive definite (check Q1 > 0)')
        delta_f = -lapack.dpotrs(chol_h, grad, lower=1)[0]
        if np.max(rows @ delta_f - upper) > self.tolerance:
            try:
                delta_f = self._solve_osqp(hess, grad, rows, upper, len(cone))
            except QpError:
                if torque is None:
                    raise
                self.last_torque_bounds_met = False
                if relaxation is not None:
                    try:
                        return self._solve_relaxed(
                            chol, g_mat, d_vec, q1, q2, f_ref, cone, cone_upper, torque,
                            relaxation)
                    except QpError:
                        pass    # numerically failed: the cone-only solve below
                delta_f = -lapack.dpotrs(chol_h, grad, lower=1)[0]
                if np.max(cone @ delta_f - cone_upper) > self.tolerance:
                    delta_f = self._solve_osqp(hess, grad, cone, cone_upper, len(cone))
        f_r = f_ref + delta_f
        delta_fb = g_mat @ delta_f - d_vec
        return f_r, delta_f, delta_fb, no_relaxation

    def _solve_relaxed(self, chol, g_mat, d_vec, q1, q2, f_ref, cone, cone_upper, torque,
                       relaxation):
        """The QP in (δ_f, δ_j) of the module docstring, the torque rows held."""
        mass_jb, jc_j_t, tau_nominal, tau_lower, tau_upper = torque
        mass_jj, weight = relaxation
        nf, nj = g_mat.shape[1], len(tau_nominal)
        k_mat = lapack.dpotrs(chol, np.ascontiguousarray(mass_jb.T), lower=1)[0]
        # δ_fb = E x − d with x = (δ_f, δ_j). Q₂ weighs the forces' part G δ_f − d only: on the
        # whole δ_fb, relaxed joint accelerations could cancel the base acceleration of any
        # force, and the solve put every contact at f_z_max.
        e_mat = np.hstack([g_mat, -k_mat])
        scale = np.diag(mass_jj)
        hess = np.zeros((nf + nj, nf + nj))
        hess[:nf, :nf] = 2.0 * (np.diag(q1) + g_mat.T @ (q2[:, None] * g_mat))
        hess[nf:, nf:] = np.diag(2.0 * weight * scale * scale)
        grad = np.concatenate([-2.0 * (g_mat.T @ (q2 * d_vec)), np.zeros(nj)])
        torque_map = np.hstack([mass_jb @ g_mat - jc_j_t, mass_jj - mass_jb @ k_mat])
        tau_base = tau_nominal - mass_jb @ d_vec
        cone_x = np.hstack([cone, np.zeros((cone.shape[0], nj))])
        rows = np.vstack([cone_x, torque_map, -torque_map])
        upper = np.concatenate([cone_upper, tau_upper - tau_base, tau_base - tau_lower])
        x = self._solve_osqp(hess, grad, rows, upper, len(cone))
        delta_f, delta_j = x[:nf], x[nf:]
        self.last_relaxed = True
        return f_ref + delta_f, delta_f, e_mat @ x - d_vec, delta_j

    def _cone(self, num_contacts):
        if num_contacts not in self._cones:
            self._cones[num_contacts] = (
                cone_matrix(num_contacts, self.mu),
                cone_bounds(num_contacts, self.fz_min, self.fz_max))
        return self._cones[num_contacts][0]

    def _solve_osqp(self, hess, grad, rows, upper, cone_rows):
        """OSQP on min ½ δᵀ H δ + gᵀ δ, rows δ <= upper; the first cone_rows are the cone."""
        self.last_used_osqp = True
        nf = hess.shape[0]
        key = rows.shape
        entry = self._solvers.get(key)
        dense_a = np.asarray(rows, dtype=float).ravel(order='F')
        if entry is None:
            p_rows, p_cols = np.triu_indices(nf)
            order = np.lexsort((p_rows, p_cols))      # CSC: column-major, rows ascending
            p_rows, p_cols = p_rows[order], p_cols[order]
            indptr = np.concatenate([[0], np.cumsum(np.bincount(p_cols, minlength=nf))])
            p_mat = sp.csc_matrix((hess[p_rows, p_cols], p_rows, indptr), shape=(nf, nf))
            # Dense pattern, explicit zeros kept: the values change, the pattern must not.
            n_rows = rows.shape[0]
            a_mat = sp.csc_matrix((dense_a, np.tile(np.arange(n_rows), nf),
                                   np.arange(nf + 1) * n_rows), shape=rows.shape)
            solver = osqp.OSQP()
            solver.setup(p_mat, grad, a_mat, np.full(n_rows, -np.inf), upper,
                         **self.osqp_settings)
            entry = dict(solver=solver, rows=p_rows, cols=p_cols)
            self._solvers[key] = entry
        else:
            entry['solver'].update(Px=hess[entry['rows'], entry['cols']], q=grad, u=upper,
                                   Ax=dense_a)
        result = entry['solver'].solve(raise_error=False)
        status = result.info.status_val
        self.last_iterations = int(result.info.iter)
        accepted = (osqp.SolverStatus.OSQP_SOLVED, osqp.SolverStatus.OSQP_SOLVED_INACCURATE)
        if status not in accepted or result.x is None or not np.isfinite(result.x).all():
            raise QpError(f'OSQP status {result.info.status}')
        violation = float(np.max(rows @ result.x - upper))
        if violation > 1e-3:
            what = 'friction cone' if np.max(rows[:cone_rows] @ result.x
                                             - upper[:cone_rows]) > 1e-3 else 'torque limits'
            raise QpError(f'QP solution outside the {what} by {violation:.2e}')
        return np.array(result.x)
