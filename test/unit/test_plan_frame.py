"""A plan moved to where the robot stands (humanoid_executive.plan_frame): a planar rigid transform
of every world-frame quantity of a MotionPlan message, and the start checks."""
import math

import numpy as np
import pinocchio as pin
import pytest
from humanoid_msgs.msg import MotionPlan, PlanKnot

from humanoid_description import graph
from humanoid_executive import plan_frame
from humanoid_executive.phase_manager_node import plan_identity, plan_receipt, stamp_key

LIMITS = plan_frame.StartLimits(linear_speed=0.1, angular_speed=0.3, tilt=0.05,
                                surface_tolerance=0.025, fixed_distance=0.02, fixed_yaw=0.05)


def quat_of_yaw_pitch(yaw, pitch):
    q = pin.Quaternion(pin.rpy.rpyToMatrix(0.0, pitch, yaw))
    return np.array([q.x, q.y, q.z, q.w])


def rot(q_xyzw):
    x, y, z, w = q_xyzw
    return pin.Quaternion(w, x, y, z).toRotationMatrix()


def vec(msg):
    return np.array([msg.x, msg.y, msg.z])


def set3(msg, values):
    msg.x, msg.y, msg.z = (float(v) for v in values)


def set4(msg, values):
    msg.x, msg.y, msg.z, msg.w = (float(v) for v in values)


def canonical_plan():
    """Two knots of a jump-like plan in the planner's frame: feet around (0.0225, 0), facing +x,
    then a pitched, moving, pushing knot 0.3 m ahead."""
    rng = np.random.default_rng(3)
    plan = MotionPlan(motion='forward_jump', mode='aakd', scene='flat')
    feet = np.array([[0.0925, 0.08, 0.0], [-0.0475, 0.08, 0.0], [0.0925, -0.08, 0.0],
                     [-0.0475, -0.08, 0.0]])
    knots = []
    for k in range(2):
        knot = PlanKnot(time=0.025 * k)
        set3(knot.base_pose.position, [0.3 * k, 0.0, 0.608])
        set4(knot.base_pose.orientation, quat_of_yaw_pitch(0.0 if k == 0 else 0.2, 0.3 * k))
        for field in ('linear', 'angular'):
            set3(getattr(knot.base_twist, field), rng.normal(size=3) * k)
        set3(knot.com_position, [0.02 + 0.3 * k, 0.0, 0.627])
        for name in ('com_velocity', 'com_acceleration', 'centroidal_angular_momentum'):
            set3(getattr(knot, name), rng.normal(size=3) * k)
        for i in range(4):
            set3(knot.contact_position[i], feet[i] + [0.3 * k, 0.0, 0.0])
            set3(knot.contact_force[i], rng.normal(size=3) * 50.0 + [0, 0, 50.0])
        knot.joint_position = list(rng.normal(size=16))
        knots.append(knot)
    plan.knots = knots
    set4(plan.landing_base_orientation, quat_of_yaw_pitch(0.1, 0.05))
    set3(plan.landing_com_position, [0.32, 0.0, 0.62])
    set3(plan.target_axis, [0.0, 1.0, 0.0])
    return plan


def test_a_yawed_plan_starts_under_the_measured_feet_and_turns_everything_with_it():
    plan = canonical_plan()
    start = plan_frame.plan_start_pose(plan)
    assert start.x == pytest.approx(0.0225) and start.yaw == pytest.approx(0.0)
    # The robot stands 1 m ahead, 0.5 m left, turned round (after a spin).
    robot = plan_frame.PlanarPose(1.0, 0.5, math.pi - 0.05, 0.0)
    transform = plan_frame.PlanarTransform.between(start, robot)
    moved = plan_frame.transform_plan(plan, transform)
    moved_start = plan_frame.plan_start_pose(moved)
    assert (moved_start.x, moved_start.y) == pytest.approx((1.0, 0.5), abs=1e-12)
    assert plan_frame.wrap_angle(moved_start.yaw - robot.yaw) == pytest.approx(0.0, abs=1e-12)
    rotation = transform.rotation
    for before, after in zip(plan.knots, moved.knots):
        # Velocities, accelerations, momentum and forces rotate; heights stay.
        for name in ('com_velocity', 'com_acceleration', 'centroidal_angular_momentum'):
            assert vec(getattr(after, name)) == pytest.approx(rotation @ vec(getattr(before,
                                                                                 name)))
        for field in ('linear', 'angular'):
            assert vec(getattr(after.base_twist, field)) == pytest.approx(
                rotation @ vec(getattr(before.base_twist, field)))
        for i in range(4):
            assert vec(after.contact_force[i]) == pytest.approx(
                rotation @ vec(before.contact_force[i]))
            assert after.contact_position[i].z == pytest.approx(before.contact_position[i].z)
        # Quaternions compose with the heading change: R' = Rz(dyaw) R.
        q0 = [getattr(before.base_pose.orientation, a) for a in 'xyzw']
        q1 = [getattr(after.base_pose.orientation, a) for a in 'xyzw']
        assert rot(q1) == pytest.approx(rotation @ rot(q0), abs=1e-12)
        assert np.linalg.norm(q1) == pytest.approx(1.0)
        # The CoM keeps its place over the feet: offsets rotate with the plan.
        offset0 = vec(before.com_position) - vec(before.contact_position[0])
        offset1 = vec(after.com_position) - vec(after.contact_position[0])
        assert offset1 == pytest.approx(rotation @ offset0)
        assert after.joint_position == pytest.approx(before.joint_position)
    # The landing spot moves 0.3 m along the robot's heading (backwards in the world here).
    jump = vec(moved.knots[1].contact_position[0]) - vec(moved.knots[0].contact_position[0])
    assert jump[:2] == pytest.approx(0.3 * np.array([math.cos(robot.yaw),
                                                     math.sin(robot.yaw)]))
    assert vec(moved.target_axis) == pytest.approx(rotation @ [0.0, 1.0, 0.0])
    landing = [getattr(moved.landing_base_orientation, a) for a in 'xyzw']
    assert rot(landing) == pytest.approx(
        rotation @ rot([getattr(plan.landing_base_orientation, a) for a in 'xyzw']))
    assert vec(moved.landing_com_position) == pytest.approx(
        transform.point(vec(plan.landing_com_position)))
    # The original is untouched.
    assert plan_frame.plan_start_pose(plan) == start


def test_the_round_trip_gives_the_plan_back():
    plan = canonical_plan()
    transform = plan_frame.PlanarTransform.between(
        plan_frame.plan_start_pose(plan), plan_frame.PlanarPose(-0.7, 2.0, 2.5))
    back = plan_frame.transform_plan(plan_frame.transform_plan(plan, transform),
                                     transform.inverse())
    for before, after in zip(plan.knots, back.knots):
        assert vec(after.com_position) == pytest.approx(vec(before.com_position), abs=1e-12)
        assert vec(after.contact_force[1]) == pytest.approx(vec(before.contact_force[1]))
        assert [getattr(after.base_pose.orientation, a) for a in 'xyzw'] == pytest.approx(
            [getattr(before.base_pose.orientation, a) for a in 'xyzw'], abs=1e-12)


def test_the_measured_pose_is_the_contact_centre_and_the_feet_heading():
    points = np.array([[1.07, 0.6, 0.001], [0.93, 0.6, 0.0], [1.07, 0.4, 0.0],
                       [0.93, 0.4, -0.001]])
    pose = plan_frame.measured_pose(points)
    assert (pose.x, pose.y, pose.z, pose.yaw) == pytest.approx((1.0, 0.5, 0.0, 0.0))
    # Feet turned by 1.2 rad about their centre: the heading is theirs, the base's is not read.
    c, s = np.cos(1.2), np.sin(1.2)
    turned = (points - [1.0, 0.5, 0.0]) @ np.array([[c, s, 0.0], [-s, c, 0.0], [0, 0, 1.0]])
    pose = plan_frame.measured_pose(turned + [1.0, 0.5, 0.0])
    assert (pose.x, pose.y, pose.yaw) == pytest.approx((1.0, 0.5, 1.2))


def test_the_stand_pose_kinematics_put_the_feet_where_the_planner_starts():
    # The planner's start: feet centre (0.0225, 0) on the ground with the base at the origin.
    from humanoid_description.poses import pose_joint_positions
    points = plan_frame.ContactKinematics().contact_points(
        [0.0, 0.0, 0.6079], [0.0, 0.0, 0.0, 1.0], pose_joint_positions('stand'))
    pose = plan_frame.measured_pose(points)
    assert (pose.x, pose.y) == pytest.approx((0.0225, 0.0), abs=2e-3)
    assert abs(pose.z) < 0.01


def test_a_moving_robot_is_named_with_by_how_much():
    assert plan_frame.stillness_problem([True] * 4, 0.02, 0.1, 0.01, LIMITS) == ''
    problem = plan_frame.stillness_problem([True, False, True, True], 0.42, 0.05, 0.2, LIMITS)
    assert '1 of 4 foot contacts open' in problem
    assert 'base speed 0.42 m/s (limit 0.10)' in problem
    assert 'torso tilted 0.200 rad' in problem and 'rate' not in problem
    problem = plan_frame.stillness_problem([True] * 4, 0.0, 1.5, 0.0, LIMITS)
    assert problem == 'base rate 1.50 rad/s (limit 0.30)'


def test_a_start_off_the_plans_surface_or_a_box_scenes_start_is_refused():
    start = plan_frame.PlanarPose(0.0225, 0.0, 0.0, 0.4)      # on the platform
    assert plan_frame.start_problem(start, plan_frame.PlanarPose(0.03, 0.0, 0.01, 0.401),
                                    True, LIMITS) == ''
    ground = plan_frame.PlanarPose(-0.3, 0.0, 0.0, 0.0)
    assert "from the plan's start surface" in plan_frame.start_problem(start, ground, True,
                                                                        LIMITS)
    # On the platform's surface but moved: the box does not move with the plan.
    moved = plan_frame.PlanarPose(0.2, 0.0, 0.0, 0.4)
    assert 'fixed in the world' in plan_frame.start_problem(start, moved, True, LIMITS)
    turned = plan_frame.PlanarPose(0.0225, 0.0, 0.3, 0.4)
    assert 'fixed in the world' in plan_frame.start_problem(start, turned, True, LIMITS)
    # On flat ground anywhere, any heading.
    flat = plan_frame.PlanarPose(0.0225, 0.0, 0.0, 0.0)
    assert plan_frame.start_problem(flat, plan_frame.PlanarPose(3.0, -2.0, 3.0, 0.003),
                                    False, LIMITS) == ''


def test_an_ack_of_the_planners_copy_does_not_count_for_the_moved_plan():
    plan = canonical_plan()
    plan.header.stamp.sec = 1765000000
    moved = plan_frame.transform_plan(plan, plan_frame.PlanarTransform.between(
        plan_frame.plan_start_pose(plan), plan_frame.PlanarPose(1.0, 0.0, math.pi)))
    moved.header.stamp.sec = 12
    identities = {stamp_key(p.header.stamp): plan_identity(p) for p in (plan, moved)}
    acks = {name: graph.plan_ack_message(name, plan, plan.header.stamp)
            for name in ('wbic_node', 'mpc_node')}
    assert plan_receipt(acks, plan_identity(moved), identities,
                        ['wbic_node', 'mpc_node']) == (False, '')
    acks = {name: graph.plan_ack_message(name, moved, moved.header.stamp)
            for name in ('wbic_node', 'mpc_node')}
    assert plan_receipt(acks, plan_identity(moved), identities,
                        ['wbic_node', 'mpc_node']) == (True, '')
