"""MotionPlan dataclass -> humanoid_msgs/MotionPlan (the only module of the maths that sees ROS)."""

import numpy as np


def _point(cls, values):
    msg = cls()
    msg.x, msg.y, msg.z = (float(v) for v in values)
    return msg


def _quaternion(values_xyzw):
    from geometry_msgs.msg import Quaternion
    msg = Quaternion()
    msg.x, msg.y, msg.z, msg.w = (float(v) for v in values_xyzw)
    return msg


def stats_to_msg(stats):
    """PlanStats dataclass -> humanoid_msgs/PlanStats."""
    from humanoid_msgs.msg import PlanStats
    msg = PlanStats()
    msg.solve_time_s = float(stats.solve_time_s)
    msg.iterations = int(max(stats.iterations, 0))
    msg.solver_status = str(stats.solver_status)
    msg.max_torque_ratio = float(stats.max_torque_ratio)
    msg.max_torque_ratio_per_joint = [float(v) for v in np.ravel(
        stats.max_torque_ratio_per_joint)]
    msg.max_dynamics_residual = float(stats.max_dynamics_residual)
    msg.from_cache = bool(stats.from_cache)
    return msg


def plan_to_msg(plan, stamp=None, frame_id='world'):
    """humanoid_msgs/MotionPlan of a MotionPlan (every knot, stance then flight)."""
    from geometry_msgs.msg import Point, Vector3
    from humanoid_msgs.msg import MotionPlan, PlanKnot
    msg = MotionPlan()
    if stamp is not None:
        msg.header.stamp = stamp
    msg.header.frame_id = frame_id
    msg.motion = plan.motion
    msg.mode = plan.mode
    msg.parameter_names = list(plan.parameters)
    msg.parameter_values = [float(plan.parameters[k]) for k in plan.parameters]
    msg.scene = plan.scene
    msg.scene_height = float(plan.scene_height)
    msg.dt = float(plan.dt)
    knots = []
    for k in range(plan.n_knots):
        knot = PlanKnot()
        knot.time = float(plan.time[k])
        knot.base_pose.position = _point(Point, plan.base_position[k])
        knot.base_pose.orientation = _quaternion(plan.base_orientation[k])
        knot.base_twist.linear = _point(Vector3, plan.base_linear_velocity[k])
        knot.base_twist.angular = _point(Vector3, plan.base_angular_velocity[k])
        knot.joint_position = [float(v) for v in plan.joint_position[k]]
        knot.joint_velocity = [float(v) for v in plan.joint_velocity[k]]
        knot.com_position = _point(Point, plan.com_position[k])
        knot.com_velocity = _point(Vector3, plan.com_velocity[k])
        knot.com_acceleration = _point(Vector3, plan.com_acceleration[k])
        knot.centroidal_angular_momentum = _point(Vector3, plan.cam[k])
        knot.contact_position = [_point(Point, c) for c in plan.contact_position[k]]
        knot.contact_force = [_point(Vector3, f) for f in plan.contact_force[k]]
        knot.in_contact = [bool(v) for v in plan.in_contact[k]]
        knots.append(knot)
    msg.knots = knots
    msg.liftoff_time = float(plan.liftoff_time)
    msg.touchdown_time = float(plan.touchdown_time)
    msg.flight_joint_position = [float(v) for v in plan.flight_joint_position]
    msg.landing_joint_position = [float(v) for v in plan.landing_joint_position]
    msg.landing_base_orientation = _quaternion(plan.landing_base_orientation)
    msg.landing_com_position = _point(Point, plan.landing_com_position)
    msg.target_rotation = float(plan.target_rotation)
    msg.target_axis = _point(Vector3, plan.target_axis)
    msg.flight_corrections = [str(name) for name in plan.flight_corrections]
    msg.measured_start = bool(plan.measured_start)
    msg.stats = stats_to_msg(plan.stats)
    return msg
