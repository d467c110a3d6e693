"""A request next to a converged one starts from its solution and reaches the cold plan."""
import numpy as np
import pytest

pytestmark = pytest.mark.slow


@pytest.fixture(scope='module')
def settings():
    from dataclasses import replace

    from humanoid_planner.planner import PlannerSettings
    # A generous limit: the shared 2-core machine can slow a solve several times over.
    return replace(PlannerSettings(), time_limit_s=300.0)


def test_neighbouring_distance_is_warm_started_and_matches_the_cold_plan(settings):
    from humanoid_planner.planner import Planner
    warm = Planner(settings)
    base = warm.plan('forward_jump', 'aakd')
    assert base.stats.success and base.stats.warm_started_from is None
    # The same request again is not warm started from itself: it is served from the cache.
    assert warm.plan('forward_jump', 'aakd').stats.from_cache
    near = warm.plan('forward_jump', 'aakd', ['distance'], [0.38])
    assert near.stats.success
    assert near.stats.warm_started_from == {'distance': pytest.approx(0.4)}
    warm.warm_start = False      # the same NLP, solved from the reference
    cold = warm.plan('forward_jump', 'aakd', ['distance'], [0.38], use_cache=False)
    assert cold.stats.success and cold.stats.warm_started_from is None
    assert near.stats.iterations < cold.stats.iterations
    # One optimum: the plans agree to the solver's tolerance, not just to the task.
    assert near.stats.cost_terms['total'] == pytest.approx(cold.stats.cost_terms['total'],
                                                           rel=1e-4)
    assert np.abs(near.joint_position - cold.joint_position).max() < 1e-3
    assert near.stats.max_torque_ratio == pytest.approx(cold.stats.max_torque_ratio, abs=1e-3)


def test_other_shapes_and_motions_are_not_neighbours(settings):
    from humanoid_planner.planner import Planner
    planner = Planner(settings)
    task, mode = planner.validate('forward_jump', 'aakd')
    shape = planner.problem_key(task, mode)
    values = planner._parameter_vector(task)
    assert planner._nearest(shape, 'forward_jump', values) is None     # nothing solved yet
    longer, _ = planner.validate('vertical_jump', 'aakd', ['flight_duration'], [0.45])
    assert planner.problem_key(longer, 'aakd') != planner.problem_key(
        planner.validate('vertical_jump', 'aakd')[0], 'aakd')    # flight time: another NLP
