"""The block-assembled derivatives of knot-separable NLP terms against casadi's own."""
import casadi as cs
import numpy as np
import pytest

from humanoid_planner.knot_terms import KnotFunctionCache, KnotTerm, structured_derivatives

NX, M = 4, 5


def _terms():
    x = cs.SX.sym('x', NX)
    prev = cs.SX.sym('x_prev', NX)
    a = cs.SX.sym('a')
    ref = cs.SX.sym('ref', NX)
    # Nonlinear in one knot, in a knot and its predecessor, with broadcast and per-knot args.
    single = cs.Function('single', [x, a], [cs.vertcat(cs.sin(x[0]) * x[1] ** 2, a * x[2] * x[3],
                                                        cs.exp(0.3 * x[1]))])
    pair = cs.Function('pair', [x, prev, a], [cs.vertcat(x[0] * prev[1] - a * prev[0] ** 3,
                                                         cs.cos(x[3] - prev[2]))])
    cost = cs.Function('cost', [x, ref], [cs.sumsqr(x - ref) + x[0] ** 2 * x[2] ** 2])
    smooth = cs.Function('smooth', [x, prev], [cs.sumsqr(x - prev) * (1 + prev[3] ** 2)])
    return single, pair, cost, smooth


def _problem(cache=None, terms=None):
    single, pair, cost, smooth = terms or _terms()
    v = cs.MX.sym('v', NX * M)
    p_x0 = cs.MX.sym('x0', NX)
    p_a = cs.MX.sym('a')
    p_ref = cs.MX.sym('ref', NX, M)
    params = cs.vertcat(p_x0, p_a, cs.vec(p_ref))
    x = cs.reshape(v, NX, M)
    prev = cs.horzcat(p_x0, x[:, :-1])
    constraints = [KnotTerm('single', single, 0, M, False, (p_a,)),
                   KnotTerm('pair', pair, 0, 3, True, (p_a,)),
                   KnotTerm('pair_tail', pair, 3, 2, True, (2.0 * p_a,)),
                   KnotTerm('last', single, M - 1, 1, False, (p_a,))]
    costs = [KnotTerm('cost', cost, 0, M, False, (p_ref,)),
             KnotTerm('smooth', smooth, 0, M, True)]
    g = cs.vertcat(*[cs.vec(t.evaluate(x, prev)) for t in constraints])
    f = sum(cs.sum2(t.evaluate(x, prev)) for t in costs)
    jac_g, hess_lag = structured_derivatives(constraints, costs, v, params, x, prev,
                                             cache=cache)
    return v, params, f, g, jac_g, hess_lag


@pytest.mark.parametrize('shared', [False, True])
def test_jacobian_and_hessian_match_casadis_own(shared):
    # shared: the blocks come from a KnotFunctionCache that an earlier problem filled.
    cache, terms = (KnotFunctionCache(), _terms()) if shared else (None, None)
    if shared:
        _problem(cache, terms)
    v, params, f, g, jac_g, hess_lag = _problem(cache, terms)
    lam_f = cs.MX.sym('lam_f')
    lam_g = cs.MX.sym('lam_g', g.numel())
    reference = cs.Function('reference', [v, params, lam_f, lam_g],
                            [g, cs.jacobian(g, v),
                             cs.triu(cs.hessian(lam_f * f + cs.dot(lam_g, g), v)[0])])
    rng = np.random.default_rng(3)
    for _ in range(3):
        xv = rng.normal(size=v.numel())
        pv = rng.normal(size=params.numel())
        lf, lg = rng.normal(), rng.normal(size=g.numel())
        g_ref, j_ref, h_ref = (np.array(m) for m in reference(xv, pv, lf, lg))
        g_out, j_out = (np.array(m) for m in jac_g(xv, pv))
        h_out = np.array(hess_lag(xv, pv, lf, lg))
        assert g_out == pytest.approx(g_ref, abs=1e-12)
        assert j_out == pytest.approx(j_ref, abs=1e-12)
        assert h_out == pytest.approx(h_ref, abs=1e-12)


def test_hessian_is_upper_triangular_and_skips_the_start():
    v, params, _, _, jac_g, hess_lag = _problem()
    assert hess_lag.sparsity_out(0).is_triu()
    assert hess_lag.size_out(0) == (v.numel(), v.numel())
    # The first knot's predecessor is the start (a parameter): no column for it.
    assert jac_g.size_out(1) == (jac_g.size1_out(0), v.numel())


def test_a_function_cache_builds_each_function_and_block_once():
    cache = KnotFunctionCache()
    built = []

    def build():
        built.append(1)
        return _terms()[0]
    single = cache.function('single', build)
    assert cache.function('single', build) is single and len(built) == 1
    term = KnotTerm('single', single, 0, M, False)
    blocks = cache.derivatives(term, NX, None)
    assert cache.derivatives(KnotTerm('single', single, 2, 3, False), NX, None) is blocks
    # Another name (the kernels' file names follow it) or another Function: its own blocks.
    assert cache.derivatives(KnotTerm('other', single, 0, M, False), NX, None) is not blocks
    assert cache.derivatives(KnotTerm('single', _terms()[0], 0, M, False), NX,
                             None) is not blocks
