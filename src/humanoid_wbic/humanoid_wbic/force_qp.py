"""The WBIC's reaction-force QP (Kim et al. 2019, eq. (12)-(14) there; CONTROL.md step 3).

    min  δ_fᵀ Q₁ δ_f + δ_fbᵀ Q₂ δ_fb
    s.t. S_fb (A q̈ + b + g) = S_fb J_cᵀ f_r,   q̈ = q̈^cmd + [δ_fb; 0],   f_r = f_r^ref + δ_f,
         f_r in the friction pyramid |f_x|, |f_y| <= μ f_z,  f_z_min <= f_z <= f_z_max.

The six equalities are eliminated: with A_fb = S_fb A S_fbᵀ (6 x 6, positive definite) and
r = S_fb (A q̈^cmd + b + g − J_cᵀ f^ref),

    δ_fb = A_fb⁻¹ (S_fb J_cᵀ δ_f − r) = G δ_f − d,

so the floating-base dynamics hold exactly (to round-off) whatever the QP's accuracy, and the QP
is in δ_f alone (3 n_c <= 12 variables, 6 n_c inequalities):

    min ½ δ_fᵀ H δ_f + gᵀ δ_f,  H = 2 (Q₁ + Gᵀ Q₂ G),  g = −2 Gᵀ Q₂ d.

Solve: first the unconstrained minimiser (a Cholesky solve); if it lies in the cone it is the
optimum (convex QP) and we are done - the common case when f^ref is feasible. Otherwise OSQP,
set up once per contact count (constant constraint matrix, dense upper-triangular P pattern)
and then only updated (P values, q, u) and warm-started.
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

    def solve(self, mass_fb, jc_fb_t, residual, f_ref, q1, q2):
        """Return (f_r, δ_f, δ_fb).

        mass_fb: A_fb (6 x 6); jc_fb_t: S_fb J_cᵀ (6 x 3nc); residual: r (6);
        f_ref (3nc); q1 (3nc) and q2 (6): diagonals of Q₁, Q₂ (> 0).
        Raises QpError when the cone cannot be met (OSQP not solved or the solution outside
        the cone by more than 1e-3 N).
        """
        nf = jc_fb_t.shape[1]
        chol, info = lapack.dpotrf(mass_fb, lower=1)
        if info != 0:
            raise QpError(f'floating-base mass matrix not positive definite (info {info})')
        g_mat = lapack.dpotrs(chol, jc_fb_t, lower=1)[0]
        d_vec = lapack.dpotrs(chol, residual, lower=1)[0]
        if nf == 0:
            return np.zeros(0), np.zeros(0), -d_vec
        q2g = q2[:, None] * g_mat
        hess = 2.0 * (np.diag(q1) + g_mat.T @ q2g)
        grad = -2.0 * (q2g.T @ d_vec)
        num_contacts = nf // 3
        cone = self._cone(num_contacts)
        upper = self._cones[num_contacts][1] - cone @ f_ref
        self.last_used_osqp = False
        self.last_iterations = 0
        chol_h, info = lapack.dpotrf(hess, lower=1)
        if info != 0:
            raise QpError('QP Hessian not positive definite (check Q1 > 0)')
        delta_f = -lapack.dpotrs(chol_h, grad, lower=1)[0]
        if np.max(cone @ delta_f - upper) > self.tolerance:
            delta_f = self._solve_osqp(num_contacts, hess, grad, cone, upper)
        f_r = f_ref + delta_f
        delta_fb = g_mat @ delta_f - d_vec
        return f_r, delta_f, delta_fb

    def _cone(self, num_contacts):
        if num_contacts not in self._cones:
            self._cones[num_contacts] = (
                cone_matrix(num_contacts, self.mu),
                cone_bounds(num_contacts, self.fz_min, self.fz_max))
        return self._cones[num_contacts][0]

    def _solve_osqp(self, num_contacts, hess, grad, cone, upper):
        self.last_used_osqp = True
        nf = 3 * num_contacts
        entry = self._solvers.get(num_contacts)
        if entry is None:
            rows, cols = np.triu_indices(nf)
            order = np.lexsort((rows, cols))          # CSC: column-major, rows ascending
            rows, cols = rows[order], cols[order]
            indptr = np.concatenate([[0], np.cumsum(np.bincount(cols, minlength=nf))])
            p_mat = sp.csc_matrix((hess[rows, cols], rows, indptr), shape=(nf, nf))
            solver = osqp.OSQP()
            lower = np.full(cone.shape[0], -np.inf)
            solver.setup(p_mat, grad, sp.csc_matrix(cone), lower, upper, **self.osqp_settings)
            entry = dict(solver=solver, rows=rows, cols=cols, cone=cone)
            self._solvers[num_contacts] = entry
        else:
            entry['solver'].update(Px=hess[entry['rows'], entry['cols']], q=grad, u=upper)
        result = entry['solver'].solve(raise_error=False)
        status = result.info.status_val
        self.last_iterations = int(result.info.iter)
        accepted = (osqp.SolverStatus.OSQP_SOLVED, osqp.SolverStatus.OSQP_SOLVED_INACCURATE)
        if status not in accepted or result.x is None or not np.all(np.isfinite(result.x)):
            raise QpError(f'OSQP status {result.info.status}')
        violation = float(np.max(cone @ result.x - upper))
        if violation > 1e-3:
            raise QpError(f'QP solution outside the friction cone by {violation:.2e} N')
        return np.array(result.x)
