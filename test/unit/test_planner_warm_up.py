"""Planner.warm_up: every orientation sequence's model and per-knot derivative blocks are built
once, at start, and each problem after it only assembles its NLP."""
import pytest

from humanoid_planner import knot_terms, optimizer
from humanoid_planner.optimizer import KinoDynamicProblem
from humanoid_planner.planner import Planner, PlannerSettings

MODEL_FACTORIES = ('_dynamics_function', '_kinematics_function', '_torque_function',
                   '_foot_separation_function', '_knee_separation_function',
                   '_knee_height_function', '_capture_point_function', '_foot_approach_function',
                   'flight_torque_function')


def _built_again(*args, **kwargs):
    raise AssertionError('built again after the warm-up')


@pytest.fixture(scope='module')
def warm_planner():
    planner = Planner(PlannerSettings(), plan_cache=None, warm_start=False)
    assert planner.warm_up() > 0.0
    return planner


@pytest.mark.parametrize('motion, cuts', [('platform_backflip', True), ('spin180', False)])
def test_a_problem_after_the_warm_up_builds_no_model_function_or_block(
        warm_planner, monkeypatch, motion, cuts):
    for name in MODEL_FACTORIES:
        monkeypatch.setattr(KinoDynamicProblem, name, _built_again)
    monkeypatch.setattr(optimizer, 'forearm_clearance_function', _built_again)
    monkeypatch.setattr(knot_terms, '_local_derivatives', _built_again)
    task, _ = warm_planner.validate(motion)
    problem, _ = warm_planner.problem(task, 'aakd', flight_torque_cuts=cuts)
    shared = warm_planner._knot_functions[task.sequence]
    assert problem.functions['dynamics'] is shared.function('dynamics', _built_again)
    assert problem.solver is not None
