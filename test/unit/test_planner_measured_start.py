"""Plans from a measured stance (Planner.plan(start=...)): the start moved into the planner's
frame, checked, and solved from there with the stand pose's solution (primal and dual values)
as the first guess."""
import math

import numpy as np
import pytest

from humanoid_description.joints import JOINT_NAMES
from humanoid_planner.reference import initial_configuration


def quat_of_yaw(yaw):
    return (0.0, 0.0, math.sin(0.5 * yaw), math.cos(0.5 * yaw))


@pytest.fixture(scope='module')
def planner():
    from dataclasses import replace

    from humanoid_planner.planner import Planner, PlannerSettings
    # A generous limit: the shared 2-core machine can slow a solve several times over.
    return Planner(replace(PlannerSettings(), time_limit_s=300.0))


def world_stand(planner, task, x, y, yaw):
    """(base position, quaternion, joints) of the stand pose standing at (x, y), facing yaw."""
    q = initial_configuration(planner.kinematics(task.sequence).numeric, task.start_surface)
    c, s = math.cos(yaw), math.sin(yaw)
    base = np.array([x + c * q[0] - s * q[1], y + s * q[0] + c * q[1], q[2]])
    return base, quat_of_yaw(yaw), q[6:]


@pytest.mark.parametrize('motion', ['backflip', 'spin180'])
def test_the_stand_pose_anywhere_is_the_stand_pose_in_the_planners_frame(planner, motion):
    task, _ = planner.validate(motion)
    nominal = initial_configuration(planner.kinematics(task.sequence).numeric,
                                    task.start_surface)
    for x, y, yaw in ((0.0, 0.0, 0.0), (1.3, -0.4, 2.0), (-2.0, 0.7, -math.pi + 0.05)):
        q = np.asarray(planner.start_configuration(task, *world_stand(planner, task, x, y, yaw)))
        assert q == pytest.approx(nominal, abs=2e-6)


def test_a_start_that_is_not_a_robots_numbers_is_refused(planner):
    task, _ = planner.validate('vertical_jump')
    base, quat, joints = world_stand(planner, task, 0.0, 0.0, 0.0)
    with pytest.raises(ValueError, match='joint positions: 15 values, 16 expected'):
        planner.start_configuration(task, base, quat, joints[:15])
    with pytest.raises(ValueError, match='base position: not finite'):
        planner.start_configuration(task, [0.0, math.nan, 0.6], quat, joints)
    with pytest.raises(ValueError, match='quaternion norm 2.0000'):
        planner.start_configuration(task, base, (0.0, 0.0, 0.0, 2.0), joints)
    knee = JOINT_NAMES.index('left_knee')
    bent = np.array(joints, dtype=float)
    bent[knee] = 9.0
    with pytest.raises(ValueError, match='start joint left_knee = 9.000 rad'):
        planner.start_configuration(task, base, quat, bent)


def test_a_plan_from_a_turned_out_stance_starts_there_and_keeps_the_stand_poses(planner):
    stand = planner.plan('vertical_jump')
    assert stand.stats.success and not stand.measured_start
    task, _ = planner.validate('vertical_jump')
    base, quat, joints = world_stand(planner, task, 0.8, 0.3, 1.0)
    joints = np.array(joints, dtype=float)
    # Toes out by 0.15 rad (equal values: the right yaw axis mirrors the left's), as a landing
    # leaves them.
    joints[JOINT_NAMES.index('left_hip_yaw')] = -0.15
    joints[JOINT_NAMES.index('right_hip_yaw')] = -0.15
    plan = planner.plan('vertical_jump', start=(base, quat, joints))
    assert plan.stats.success, plan.stats.solver_status
    assert plan.measured_start and plan.stats.warm_started_from == stand.parameters
    assert plan.stats.max_torque_ratio <= 1.0
    q0 = np.asarray(planner.start_configuration(task, base, quat, joints))
    assert plan.joint_position[0] == pytest.approx(q0[6:], abs=1e-9)
    # Its knot 0 stands where the robot's feet are, moved to the planner's frame: the toes
    # 0.15 rad out each, the contact points' centre the stand pose's.
    points = plan.contact_position[0]
    for toe, heel, sign in ((0, 1, 1.0), (2, 3, -1.0)):
        along = points[toe] - points[heel]
        assert math.atan2(along[1], along[0]) == pytest.approx(sign * 0.15, abs=0.02)
    assert points.mean(axis=0)[:2] == pytest.approx(
        stand.contact_position[0].mean(axis=0)[:2], abs=1e-6)
    # The stance holds those points until lift-off.
    assert np.abs(plan.contact_position[:task.n_stance + 1] - points).max() < 1e-6
    # Another request: the stand pose's plan and its solution are as they were.
    again = planner.plan('vertical_jump')
    assert again.stats.from_cache and not again.measured_start
    assert np.array_equal(again.joint_position, stand.joint_position)
    shape = planner.problem_key(task, 'aakd')
    assert len(planner._stored_solutions(shape)) == 1


def test_a_guess_that_fails_is_solved_again_from_the_reference(planner):
    from dataclasses import replace
    planner.plan('vertical_jump')
    task, _ = planner.validate('vertical_jump')
    shape = planner.problem_key(task, 'aakd')
    stored = planner._stored_solutions(shape)
    saved = list(stored)
    # A neighbour whose values IPOPT cannot start from (not a time limit): the guess fails at
    # once, and the reference's guess converges in the time left.
    stored[:] = [replace(s, x=np.full_like(s.x, np.nan)) for s in saved]
    try:
        base, quat, joints = world_stand(planner, task, 0.0, 0.0, 0.0)
        joints = np.array(joints, dtype=float)
        joints[JOINT_NAMES.index('left_hip_yaw')] = -0.1
        plan = planner.plan('vertical_jump', start=(base, quat, joints))
    finally:
        stored[:] = saved
    assert plan.stats.success, plan.stats.solver_status
    assert plan.measured_start and plan.stats.warm_started_from is None


@pytest.mark.slow
def test_a_flip_from_an_unmirrored_stance_flies_mirrored_from_mid_flight(planner):
    """A landing leaves the feet unmirrored. The flip's stance starts there and its joints
    mirror from the flight's middle on, so the flight carries no roll or yaw momentum of its
    own: unmirrored to touchdown, a back flip from two spins' stance flew twisted and fell."""
    from humanoid_planner.optimizer import MIRRORED_JOINTS
    from humanoid_planner.planner import SYMMETRY_TOLERANCE
    task, _ = planner.validate('backflip')
    base, quat, joints = world_stand(planner, task, 0.3, -0.2, 0.5)
    joints = np.array(joints, dtype=float)
    joints[JOINT_NAMES.index('left_hip_yaw')] = -0.15    # the left toe out, the right straight
    plan = planner.plan('backflip', start=(base, quat, joints))
    assert plan.stats.success, plan.stats.solver_status
    assert plan.measured_start and plan.stats.max_torque_ratio <= 1.0
    left, right = np.array(MIRRORED_JOINTS).T
    halves = plan.joint_position[:, left] - plan.joint_position[:, right]
    assert np.abs(halves[0]).max() == pytest.approx(0.15)
    # Decision knot j is knot j + 1: mirrored from the flight's middle to touchdown.
    mirrored = 1 + task.n_stance + task.n_flight // 2
    assert np.abs(halves[mirrored:]).max() <= SYMMETRY_TOLERANCE + 1e-6
    assert np.abs(plan.base_angles[task.n_stance + 1:, 1:]).max() <= SYMMETRY_TOLERANCE + 1e-6
    # The flight's roll and yaw momentum: what the mirror's tolerance leaves (the rates of
    # 0.01 rad bands over a knot), against the 9.6 kg m^2/s of the turn.
    lift = int(plan.liftoff_index)
    roll, turn, yaw = np.asarray(plan.cam)[lift]
    assert abs(roll) < 0.2 and abs(yaw) < 0.2 and turn < -9.0
    # Its crouch keeps the forearms off the floor (planned from two spins' stance without a
    # floor under them, a forearm went 2 cm into it).
    from test_planner import forearm_lowest_points
    lowest = forearm_lowest_points(plan)[:task.n_stance + 1]
    assert lowest.min() >= planner.settings.min_stance_forearm_height - 1e-5


# A back flip's landing stance, the last /robot_state of a closed-loop back flip's bag (world
# frame; base xyz, quaternion xyzw, then the joints): feet 0.5 m apart, toes 0.41 rad out.
BACKFLIP_LANDING_STANCE = (
    (-0.307, 0.0015, 0.6146), (0.0001, -0.0027, -0.0425, -0.9991),
    (0.4069, 0.3116, -0.2124, 0.6873, -0.5135, 0.0008, 0.1471, -0.6004,
     0.4249, 0.2643, -0.0946, 0.6353, -0.5758, 0.0002, 0.1455, -0.6004))


@pytest.mark.slow
def test_a_stance_over_the_actuator_model_is_cut_back_inside_it(planner):
    """Eq. (14)'s stance torque leaves out the legs' own inertia. From a back flip's wide
    landing stance the front flip's push leaves the actuator model by the exact check
    (right hip pitch 1.05x); the stance's torque cuts bring every knot back within it."""
    plan = planner.plan('frontflip', start=BACKFLIP_LANDING_STANCE)
    assert plan.stats.success, plan.stats.solver_status
    assert plan.measured_start and plan.stats.torque_cut_rounds >= 1
    assert plan.stats.max_torque_ratio <= 1.0
    task, _ = planner.validate('frontflip')
    cut_shapes = [key for key in planner._problems if key[:len(planner.problem_key(task, 'aakd'))]
                  == planner.problem_key(task, 'aakd') and key[-1]]
    assert cut_shapes, 'no problem with the stance-torque cut rows was built'


@pytest.mark.slow
def test_a_flip_the_stance_cannot_reach_is_refused_with_where_it_fails(planner):
    """From a back flip's 0.5 m wide landing stance the legs cannot lift the CoM to the back
    flip's lift-off height: the plan fails, and its status says where (the lift-off knot's
    CoM, out of the legs' reach by ~5 cm)."""
    plan = planner.plan('backflip', start=BACKFLIP_LANDING_STANCE)
    task, _ = planner.validate('backflip')
    assert not plan.stats.success
    group, gap, knot = plan.stats.largest_gap
    assert group == 'kinematics' and gap > 0.01 and knot == task.n_stance
    assert 'largest gap: kinematics' in plan.stats.solver_status
    assert 'the last stance knot' in plan.stats.solver_status


def test_a_solutions_multipliers_are_laid_out_by_constraint_group():
    """A measured start's problem has rows the stand pose's has not (the forearm floor): the
    stand pose's multipliers warm start it group by group, the new rows at zero."""
    from dataclasses import replace

    from humanoid_planner.planner import Solution, group_multipliers
    solution = Solution('m', {}, {}, np.zeros(1), np.zeros(1), np.arange(5.0),
                        (('dynamics', 0, 2), ('torque', 2, 3)))
    same = (('dynamics', 0, 2), ('torque', 2, 3))
    assert group_multipliers(same, solution) is solution.lam_g
    floor = (('dynamics', 0, 2), ('forearm_height', 2, 4), ('torque', 6, 3))
    assert group_multipliers(floor, solution).tolist() == [0, 1, 0, 0, 0, 0, 2, 3, 4]
    resized = (('dynamics', 0, 3), ('torque', 3, 3))
    assert group_multipliers(resized, solution).tolist() == [0, 0, 0, 2, 3, 4]
    assert not group_multipliers(floor, replace(solution, groups=())).any()
