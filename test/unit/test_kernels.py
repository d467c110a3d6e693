"""Compiled derivative kernels: the same values bit for bit, built once, keyed by the algorithm."""
import os
import shutil

import casadi as cs
import numpy as np
import pytest

from humanoid_planner.kernels import KernelCache

pytestmark = pytest.mark.skipif(shutil.which('gcc') is None, reason='needs a C compiler')


def _block(scale=0.3, name='block'):
    """A nonlinear function of a few hundred instructions, like a knot's derivative block."""
    x = cs.SX.sym('x', 12)
    lam = cs.SX.sym('lam', 3)
    out = cs.SX.zeros(3)
    for i in range(12):
        out[i % 3] += cs.sin(scale * x[i]) * cs.cos(x[(i + 5) % 12]) * cs.exp(-x[(i + 1) % 12])
    return cs.Function(name, [x, lam], [cs.vertcat(lam * out, cs.dot(lam, out) ** 2)])


def _inputs(fn, seed=0):
    rng = np.random.default_rng(seed)
    return [rng.normal(size=fn.size_in(i)) for i in range(fn.n_in())]


def test_kernel_matches_the_virtual_machine_bit_for_bit_and_is_read_back(tmp_path):
    fn = _block()
    cache = KernelCache(str(tmp_path), min_instructions=0)
    kernel = cache.kernel(fn)
    assert cache.compiled == 1 and cache.loaded == 0
    assert kernel.is_a('External')
    for seed in range(3):
        args = _inputs(fn, seed)
        assert np.array_equal(np.array(kernel(*args)), np.array(fn(*args)))
    # Mapped over knots, as the NLP calls it.
    args = [np.tile(a, (1, 7)) for a in _inputs(fn, 4)]
    assert np.array_equal(np.array(kernel.map(7)(*args)), np.array(fn.map(7)(*args)))
    # Another process's cache over the same folder reads the library, compiles nothing.
    again = KernelCache(str(tmp_path), min_instructions=0)
    again.kernel(_block())
    assert again.compiled == 0 and again.loaded == 1
    library = os.path.basename(cache.path(fn.name(), fn))
    assert sorted(os.listdir(tmp_path)) == [library[:-3] + '.npz', library]


def test_key_follows_the_algorithm_not_the_name(tmp_path):
    cache = KernelCache(str(tmp_path), min_instructions=0)
    assert cache.path('block', _block(0.3)) == cache.path('block', _block(0.3))
    assert cache.path('block', _block(0.3)) != cache.path('block', _block(0.4))
    assert cache.path('block', _block(0.3)) != cache.path('block', _block(0.3), 'recipe 2')
    cache.kernel(_block(0.3))
    cache.kernel(_block(0.4))
    assert cache.compiled == 2


def test_derived_functions_and_their_arrays_are_read_back_without_deriving_again(tmp_path):
    source = _block()
    calls = []

    def build():
        calls.append(1)
        x, lam = source.sx_in(0), source.sx_in(1)
        out = source(x, lam)
        return ([cs.Function('first', [x, lam], [out * 2.0]),
                 cs.Function('second', [x, lam], [cs.jacobian(out, x)])],
                {'rows': np.array([3, 1, 2]), 'count': np.array(5)})
    functions, data = KernelCache(str(tmp_path), min_instructions=0).derived(
        'pair', source, 'recipe', build)
    again = KernelCache(str(tmp_path), min_instructions=0)
    read, read_data = again.derived('pair', _block(), 'recipe', build)
    assert len(calls) == 1 and again.loaded == 1 and again.compiled == 0
    assert [f.name() for f in read] == ['first', 'second'] and all(
        f.is_a('External') for f in read)
    assert np.array_equal(read_data['rows'], [3, 1, 2]) and int(read_data['count']) == 5
    args = _inputs(source, 1)
    for fresh, loaded in zip(build()[0], read):
        assert np.array_equal(np.array(loaded(*args)), np.array(fresh(*args)))
    # Another recipe is another kernel.
    KernelCache(str(tmp_path), min_instructions=0).derived('pair', source, 'recipe 2', build)
    assert len(calls) == 3


def test_small_blocks_and_a_missing_compiler_stay_in_the_virtual_machine(tmp_path):
    fn = _block()
    assert fn.n_instructions() < 2000
    assert KernelCache(str(tmp_path)).kernel(fn) is fn
    messages = []
    no_compiler = KernelCache(str(tmp_path), compiler='no-such-cc', log=messages.append,
                              min_instructions=0)
    assert no_compiler.kernel(fn) is fn
    assert messages and 'no C compiler' in messages[0]
    assert os.listdir(tmp_path) == []


def test_empty_environment_means_no_cache(monkeypatch):
    monkeypatch.setenv('HUMANOID_KERNEL_CACHE', '')
    assert KernelCache.from_environment() is None
    with pytest.raises(ValueError):
        KernelCache('')


@pytest.mark.slow
def test_a_plan_with_kernels_is_the_plan_without(tmp_path):
    """The compiled blocks change the solve's speed, not its path: the same knots."""
    from humanoid_planner.planner import Planner, PlannerSettings
    settings = PlannerSettings()
    cache = KernelCache.from_environment() or KernelCache(str(tmp_path))   # setup.sh's build
    with_kernels = Planner(settings, warm_start=False, kernel_cache=cache)
    without = Planner(settings, warm_start=False, kernel_cache=False)
    plans = [planner.plan('vertical_jump', 'aakd', use_cache=False)
             for planner in (with_kernels, without)]
    assert cache.compiled + cache.loaded > 0
    assert all(plan.stats.success for plan in plans)
    assert np.array_equal(plans[0].knots, plans[1].knots)
    assert plans[0].stats.iterations == plans[1].stats.iterations
