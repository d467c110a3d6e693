"""Knot-separable NLP terms and their exact derivatives, assembled block by block.

The kino-dynamic NLP is a sum of small per-knot functions: each constraint group and cost term
is one SX ``casadi.Function`` of a knot ``x_k`` (and, for the differences, of its predecessor
``x_{k-1}``) ``map``-ped over a range of knots. IPOPT needs the Jacobian of the constraints and
the Hessian of the Lagrangian. Letting casadi differentiate the whole expanded NLP colours a
graph of ~0.6 M instructions with ~100 directions: its Hessian alone took 60-70 s to build and
~0.13 s per evaluation (the spin's NLP on the 2-core machine). Here each term's Jacobian and
Hessian are built once, symbolically, on the term's own inputs (a few thousand instructions),
mapped over its knots like the term itself, and scattered into the global sparse matrices by a
constant assembly matrix: the same exact derivatives, built in seconds.

``KnotTerm(name, fn, first, count, uses_prev, args)``: ``fn(x, [x_prev], *args)`` over the
knot columns ``first .. first + count - 1`` of the decision matrix X (NX x m; column j is knot
j + 1, and the predecessor of column 0 is the standing start x0, a parameter, so no derivative
is taken with respect to it). ``args`` are MX expressions of the NLP parameters: one column
(broadcast to every knot) or ``count`` columns (one per knot).
"""

import functools
import inspect
from dataclasses import dataclass

import casadi as cs
import numpy as np


@dataclass
class KnotTerm:
    """One term (a constraint group or a cost part) mapped over a range of knots."""

    name: str
    fn: cs.Function
    first: int
    count: int
    uses_prev: bool
    args: tuple = ()

    def inputs(self, x, prev):
        """The mapped call's decision inputs: X's columns (and their predecessors)."""
        cols = x[:, self.first:self.first + self.count]
        if self.uses_prev:
            return [cols, prev[:, self.first:self.first + self.count]]
        return [cols]

    def evaluate(self, x, prev):
        """(n_out, count) MX: the term at each of its knots."""
        return self.fn.map(self.count)(*self.inputs(x, prev), *self.args)


class KnotFunctionCache:
    """The per-knot Functions of one robot model and their derivative blocks, built once and
    shared by every problem built on that model (one orientation sequence: every motion and
    shape that uses it). Building them is most of a problem's build: adam's symbolic model,
    the expansion, the Jacobians and Hessians, the kernels' keys."""

    def __init__(self):
        self._functions = {}
        self._derivatives = {}

    def function(self, name, build):
        """The Function called name, from build() on first use."""
        if name not in self._functions:
            self._functions[name] = build()
        return self._functions[name]

    def derivatives(self, term, nx, kernels):
        """_local_derivatives of a term, by its Function's identity (the cache holds the
        Function, so its id is not reused), name and inputs."""
        key = (id(term.fn), term.name, term.uses_prev, nx, id(kernels))
        if key not in self._derivatives:
            self._derivatives[key] = (term.fn, kernels, _local_derivatives(term, nx, kernels))
        return self._derivatives[key][2]


def _local_derivatives(term, nx, kernels=None):
    """Functions of one knot: (J nonzeros, their (row, z) pattern), (triu H nonzeros,
    their (z, z) pattern), with z = [x; x_prev] (x_prev only if the term uses it); SX, or
    their compiled twins from ``kernels`` (a kernels.KernelCache), read with their patterns
    from its folder without deriving them again."""
    fn = term.fn if term.fn.is_a('SXFunction') else term.fn.expand()
    if kernels is None:
        return _symbolic_derivatives(term.name, fn, term.uses_prev, nx)

    def build():
        jac_fn, jr, jc, hess_fn, hr, hc, n_out = _symbolic_derivatives(term.name, fn,
                                                                       term.uses_prev, nx)
        return [jac_fn, hess_fn], {'jac_rows': jr, 'jac_cols': jc, 'hess_rows': hr,
                                   'hess_cols': hc, 'outputs': np.array(n_out)}
    recipe = f'{term.uses_prev} {nx} {_derivation_code()}'
    (jac_fn, hess_fn), data = kernels.derived(f'{term.name}_derivatives', fn, recipe, build)
    return (jac_fn, data['jac_rows'], data['jac_cols'], hess_fn, data['hess_rows'],
            data['hess_cols'], int(data['outputs']))


@functools.lru_cache(maxsize=1)
def _derivation_code():
    """The code that derives the blocks (part of a compiled block's key)."""
    return inspect.getsource(_symbolic_derivatives)


def _symbolic_derivatives(name, fn, uses_prev, nx):
    """_local_derivatives of an SX Function, derived by casadi."""
    inputs = [fn.sx_in(i) for i in range(fn.n_in())]
    n_dec = 2 if uses_prev else 1
    z = cs.vertcat(*inputs[:n_dec])
    out = cs.vec(fn(*inputs))
    lam = cs.SX.sym('lam', out.numel())
    jac = cs.jacobian(out, z)
    j_rows, j_cols = jac.sparsity().get_triplet()
    hess = cs.hessian(cs.dot(lam, out), z)[0]
    h_rows, h_cols = hess.sparsity().get_triplet()
    # Keep the entries that land in the global upper triangle: x_prev's variables come before
    # x's in the decision vector, so (prev, x) pairs are kept and (x, prev) pairs dropped.
    keep = [k for k, (a, b) in enumerate(zip(h_rows, h_cols))
            if (a < nx) == (b < nx) and a <= b or (a >= nx and b < nx)]
    jac_nz = cs.vertcat(*[jac[r, c] for r, c in zip(j_rows, j_cols)]) if j_rows else cs.SX(0, 1)
    hess_nz = (cs.vertcat(*[hess[h_rows[k], h_cols[k]] for k in keep]) if keep
               else cs.SX(0, 1))
    jac_fn = cs.Function(f'{name}_jac', inputs, [jac_nz])
    hess_fn = cs.Function(f'{name}_hess', inputs + [lam], [hess_nz])
    return (jac_fn, np.array(j_rows, dtype=int), np.array(j_cols, dtype=int),
            hess_fn, np.array([h_rows[k] for k in keep], dtype=int),
            np.array([h_cols[k] for k in keep], dtype=int), out.numel())


def _global_columns(local, first, count, nx, uses_prev):
    """(count, len(local)) decision-vector index of each local z index per knot; -1 for the
    standing start's (a parameter)."""
    knots = first + np.arange(count)[:, None]
    local = np.asarray(local)[None, :]
    is_prev = local >= nx
    col = np.where(is_prev, knots - 1, knots)
    index = col * nx + np.where(is_prev, local - nx, local)
    return np.where(col < 0, -1, index)


def _assembly(rows, cols, n_rows, n_cols):
    """(sparsity, A): the sparse pattern of the entries (rows, cols) (negative ones dropped)
    and the constant matrix that sums the values onto its nonzeros (duplicates added)."""
    rows, cols = np.asarray(rows).ravel(), np.asarray(cols).ravel()
    valid = np.flatnonzero((rows >= 0) & (cols >= 0))
    keys = cols[valid] * n_rows + rows[valid]       # column-major, as casadi stores nonzeros
    unique, target = np.unique(keys, return_inverse=True)
    sparsity = cs.Sparsity.triplet(n_rows, n_cols, (unique % n_rows).tolist(),
                                   (unique // n_rows).tolist())
    assembly = cs.DM(cs.Sparsity.triplet(len(unique), rows.size, target.tolist(),
                                         valid.tolist()), np.ones(len(valid)))
    return sparsity, assembly


def structured_derivatives(constraints, costs, v, params, x, prev, kernels=None, cache=None):
    """Jacobian of g and upper-triangular Hessian of the Lagrangian, from the terms.

    constraints: KnotTerms in the order of g (each contributes vec of its (n_out, count)
    output); costs: KnotTerms of scalar cost parts (f is their sum). v, params: the NLP's MX
    symbols; x: the decision matrix reshape(v, NX, m), prev: its predecessors (column 0's
    the standing start, from params); kernels: a kernels.KernelCache for the blocks, or None
    (casadi's virtual machine); cache: a KnotFunctionCache that keeps the blocks for the next
    problem (None: built for this one). Returns casadi Functions
    ``jac_g(x, p) -> (g, jac_g_x)`` and ``hess_lag(x, p, lam_f, lam_g) -> triu(hess)`` in the
    names nlpsol expects.
    """
    nx, m = x.shape
    lam_f = cs.MX.sym('lam_f')
    ng = sum(t.fn.size1_out(0) * t.fn.size2_out(0) * t.count for t in constraints)
    lam_g = cs.MX.sym('lam_g', ng)
    j_vals, j_rows, j_cols = [], [], []
    h_vals, h_rows, h_cols = [], [], []
    g_parts = []
    offset = 0
    for is_cost, term in [(False, t) for t in constraints] + [(True, t) for t in costs]:
        jac_fn, jr, jc, hess_fn, hr, hc, n_out = (
            cache.derivatives(term, nx, kernels) if cache is not None
            else _local_derivatives(term, nx, kernels))
        inputs = term.inputs(x, prev)
        if not is_cost:
            g_parts.append(cs.vec(term.evaluate(x, prev)))
            if jr.size:
                j_vals.append(cs.vec(jac_fn.map(term.count)(*inputs, *term.args)))
                knot_rows = offset + np.arange(term.count)[:, None] * n_out + jr[None, :]
                j_rows.append(knot_rows)
                j_cols.append(_global_columns(jc, term.first, term.count, nx,
                                              term.uses_prev))
            lam = cs.reshape(lam_g[offset:offset + n_out * term.count], n_out, term.count)
            offset += n_out * term.count
        else:
            lam = cs.repmat(lam_f, n_out, 1)
        if hr.size:
            h_vals.append(cs.vec(hess_fn.map(term.count)(*inputs, *term.args, lam)))
            h_rows.append(_global_columns(hr, term.first, term.count, nx, term.uses_prev))
            h_cols.append(_global_columns(hc, term.first, term.count, nx, term.uses_prev))
    nv = nx * m
    j_sp, j_asm = _assembly(np.concatenate([r.ravel() for r in j_rows]),
                            np.concatenate([c.ravel() for c in j_cols]), ng, nv)
    jac = cs.MX(j_sp, cs.mtimes(j_asm, cs.vertcat(*j_vals)))
    # Upper triangle: row <= column (the local selection keeps those; _assembly keeps order).
    hr_all = np.concatenate([r.ravel() for r in h_rows])
    hc_all = np.concatenate([c.ravel() for c in h_cols])
    lo, hi = np.minimum(hr_all, hc_all), np.maximum(hr_all, hc_all)
    lo = np.where((hr_all < 0) | (hc_all < 0), -1, lo)
    h_sp, h_asm = _assembly(lo, hi, nv, nv)
    hess = cs.MX(h_sp, cs.mtimes(h_asm, cs.vertcat(*h_vals)))
    g = cs.vertcat(*g_parts)
    jac_g = cs.Function('nlp_jac_g', [v, params], [g, jac], ['x', 'p'], ['g', 'jac_g_x'])
    hess_lag = cs.Function('nlp_hess_l', [v, params, lam_f, lam_g], [hess],
                           ['x', 'p', 'lam_f', 'lam_g'], ['triu_hess_gamma_x_x'])
    return jac_g, hess_lag
