"""Filtered (damped) inverses used by the WBIC: kinematic pseudo-inverse and dynamically
consistent inverse.

Damping, documented once
------------------------
Every inverse of a task's Gram matrix S (S = J Jᵀ for the kinematic pseudo-inverse, S = J A⁻¹ Jᵀ
for the dynamically consistent inverse) goes through ``filtered_inverse(S, eps)``: S = U diag(s) Uᵀ
and each eigenvalue is inverted as

    1/s        for s >= eps      (exact: no damping on a well-conditioned direction)
    s/eps²     for s <  eps      (damped least squares with variable damping λ² = eps² − s²:
                                  the gain ramps to zero as s -> 0)

This is continuous at s = eps and zero at s = 0. So on well-conditioned tasks the null-space
projectors are exact (a lower-priority task disturbs a higher one only at round-off), while rank
loss (the toe-heel line of a foot, a straight knee, a task fully inside the null space of the
tasks above it) gives bounded, vanishing gains instead of a blow-up. eps is in the units of S:
m² or rad² per rad² for J Jᵀ, 1/kg (or 1/(kg m²)) for J A⁻¹ Jᵀ; see config/wbic.yaml.
"""
import numpy as np
from scipy.linalg import lapack


def _add_to_diagonal(matrix, value):
    """matrix + value I, as a new array (the same numbers as with np.eye, without building it:
    these inverses run several times a tick)."""
    out = matrix.copy()
    out.flat[::out.shape[0] + 1] += value
    return out


def _well_conditioned_solve(gram, rhs, eps):
    """S⁻¹ rhs by Cholesky when every eigenvalue of S exceeds eps (certified by a Cholesky
    factorisation of S − eps I); None otherwise."""
    shifted = _add_to_diagonal(gram, -eps)
    if lapack.dpotrf(shifted, lower=1)[1] != 0:
        return None
    chol, info = lapack.dpotrf(gram, lower=1)
    if info != 0:
        return None
    return lapack.dpotrs(chol, rhs, lower=1)[0]


def filtered_solve(gram, rhs, eps):
    """filtered_inverse(gram, eps) @ rhs, by Cholesky in the common well-conditioned case."""
    if gram.shape[0] == 0:
        return np.zeros(rhs.shape)
    out = _well_conditioned_solve(gram, rhs, eps)
    if out is None:
        out = filtered_inverse(gram, eps) @ rhs
    return out


def filtered_inverse(gram, eps):
    """Eigenvalue-filtered inverse of a symmetric positive semi-definite matrix (see module)."""
    n = gram.shape[0]
    if n == 0:
        return np.zeros((0, 0))
    if eps <= 0.0:
        raise ValueError(f'eps must be > 0, not {eps}')
    w, u, info = lapack.dsyevd(gram, compute_v=1, lower=0)
    if info != 0 or not np.isfinite(w).all():
        raise np.linalg.LinAlgError(f'eigen-decomposition failed (info {info})')
    w = np.maximum(w, 0.0)
    inv = w / np.maximum(w * w, eps * eps)    # 1/w above eps, w/eps² below
    return (u * inv) @ u.T


def damped_solve(gram, rhs, damping):
    """(S + damping I)⁻¹ rhs by Cholesky: plain damped least squares (used for the last task,
    whose own projector is never used; see wbic.py)."""
    if gram.shape[0] == 0:
        return np.zeros(rhs.shape)
    chol, info = lapack.dpotrf(_add_to_diagonal(gram, damping), lower=1)
    if info != 0:
        raise np.linalg.LinAlgError(f'damped Gram matrix not positive definite (info {info})')
    return lapack.dpotrs(chol, rhs, lower=1)[0]


def pseudo_inverse(jac, eps):
    """Filtered right pseudo-inverse J⁺ = Jᵀ (J Jᵀ)⁻¹ (nv x m)."""
    return filtered_solve(jac @ jac.T, jac, eps).T


def dynamically_consistent_inverse(jac, minv, eps):
    """Filtered dynamically consistent inverse J̄ = A⁻¹ Jᵀ (J A⁻¹ Jᵀ)⁻¹ (nv x m).

    minv: the inverse mass matrix A⁻¹ (symmetric).
    """
    jac_minv = jac @ minv
    return filtered_solve(jac_minv @ jac.T, jac_minv, eps).T
