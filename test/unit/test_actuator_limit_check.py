"""The planner's refusal of an AAKD plan the exact check puts over the actuator model."""
import numpy as np

from humanoid_description.joints import JOINT_NAMES
from humanoid_planner.planner import ACTUATOR_LIMIT_RATIO, actuator_limit_failure


def ratios_with(knot, joint, value, n=5):
    ratios = np.full((n, len(JOINT_NAMES)), 0.5)
    ratios[knot, joint] = value
    return ratios


def test_an_aakd_plan_within_the_model_everywhere_passes():
    times = np.arange(5) * 0.025
    assert actuator_limit_failure('aakd', ratios_with(2, 3, ACTUATOR_LIMIT_RATIO), times) == ''


def test_an_aakd_plan_over_the_model_at_its_touchdown_knot_is_refused_with_where():
    times = np.arange(5) * 0.025
    joint = JOINT_NAMES.index('right_hip_abad')
    reason = actuator_limit_failure('aakd', ratios_with(4, joint, 1.21), times)
    assert 'right_hip_abad at 1.21x' in reason
    assert 'knot 4 of 4' in reason and 't = 0.100 s' in reason


def test_a_kd_plan_over_the_model_is_reported_not_refused():
    times = np.arange(5) * 0.025
    assert actuator_limit_failure('kd', ratios_with(1, 0, 1.8), times) == ''


def test_a_non_finite_ratio_is_refused():
    times = np.arange(5) * 0.025
    assert 'non-finite' in actuator_limit_failure('aakd', ratios_with(1, 0, np.nan), times)
