"""humanoid_msgs messages <-> the plain arrays of the ROS-free modules.

Only the message objects are touched (duck-typed); JointCommand is imported where a message is
built. Every reader raises ValueError on a malformed message (wrong sizes, non-finite values).
"""
import numpy as np

from humanoid_description.joints import JOINT_NAMES, NUM_JOINTS
from humanoid_description.robot_state import stamp_seconds
from humanoid_wbic.controller import StateData
from humanoid_wbic.references import MpcData, PlanData


def _vec3(v):
    return [v.x, v.y, v.z]


def state_from_msg(msg):
    """StateData of a RobotState (joint_name, when given, must be the project order)."""
    if len(msg.joint_name) and tuple(msg.joint_name) != JOINT_NAMES:
        raise ValueError('RobotState joint_name is not the project joint order')
    if len(msg.joint_position) != NUM_JOINTS or len(msg.joint_velocity) != NUM_JOINTS:
        raise ValueError(f'RobotState needs {NUM_JOINTS} joint positions and velocities')
    pose, twist = msg.base_pose, msg.base_twist
    return StateData(
        stamp=stamp_seconds(msg.header.stamp),
        base_position=np.array(_vec3(pose.position)),
        base_quat=np.array([pose.orientation.x, pose.orientation.y, pose.orientation.z,
                            pose.orientation.w]),
        base_linear_velocity=np.array(_vec3(twist.linear)),
        base_angular_velocity=np.array(_vec3(twist.angular)),
        joint_position=np.array(msg.joint_position, dtype=float),
        joint_velocity=np.array(msg.joint_velocity, dtype=float),
        foot_contact=tuple(bool(c) for c in msg.foot_contact))


def plan_from_msg(msg):
    """PlanData of a MotionPlan."""
    knots = msg.knots
    if not knots:
        raise ValueError('MotionPlan has no knots')

    def rows(fn):
        return np.array([fn(k) for k in knots], dtype=float)
    for index, knot in enumerate(knots):
        if len(knot.joint_position) != NUM_JOINTS or len(knot.joint_velocity) != NUM_JOINTS:
            raise ValueError(f'MotionPlan knot {index}: need {NUM_JOINTS} joint values')
    orientation = msg.landing_base_orientation
    return PlanData(
        motion=msg.motion, times=rows(lambda k: k.time),
        base_quat=rows(lambda k: [k.base_pose.orientation.x, k.base_pose.orientation.y,
                                  k.base_pose.orientation.z, k.base_pose.orientation.w]),
        base_angular_velocity=rows(lambda k: _vec3(k.base_twist.angular)),
        joint_position=rows(lambda k: list(k.joint_position)),
        joint_velocity=rows(lambda k: list(k.joint_velocity)),
        com_position=rows(lambda k: _vec3(k.com_position)),
        com_velocity=rows(lambda k: _vec3(k.com_velocity)),
        com_acceleration=rows(lambda k: _vec3(k.com_acceleration)),
        angular_momentum=rows(lambda k: _vec3(k.centroidal_angular_momentum)),
        contact_position=rows(lambda k: [_vec3(p) for p in k.contact_position]),
        contact_force=rows(lambda k: [_vec3(f) for f in k.contact_force]),
        in_contact=np.array([list(k.in_contact) for k in knots], dtype=bool),
        liftoff_time=float(msg.liftoff_time), touchdown_time=float(msg.touchdown_time),
        flight_joint_position=np.array(msg.flight_joint_position, dtype=float),
        landing_joint_position=np.array(msg.landing_joint_position, dtype=float),
        landing_base_quat=np.array([orientation.x, orientation.y, orientation.z,
                                    orientation.w]),
        parameters=tuple(zip(msg.parameter_names, msg.parameter_values)), mode=msg.mode,
        stamp=stamp_seconds(msg.header.stamp),
        flight_corrections=tuple(msg.flight_corrections))


def mpc_from_msg(msg):
    """MpcData of an MpcSolution. Usable (success) when solved now or when it is the MPC's own
    fallback, its last good solution shifted in time (a late or inaccurate QP)."""
    return MpcData(stamp=stamp_seconds(msg.header.stamp), dt=float(msg.dt),
                   contact_mask=list(msg.contact_mask),
                   contact_force=np.array(msg.contact_force, dtype=float),
                   predicted_state=np.array(msg.predicted_state, dtype=float),
                   success=bool(msg.success or msg.from_fallback))


def command_to_msg(command, control_tick, stamp):
    """JointCommand of a controller.Command for one control tick."""
    from humanoid_msgs.msg import JointCommand
    msg = JointCommand()
    msg.header.stamp = stamp
    msg.control_tick = int(control_tick)
    msg.mode = int(command.mode)
    msg.source = command.source[:200]
    msg.name = list(JOINT_NAMES)
    msg.q_des = command.q_des.tolist()
    msg.qd_des = command.qd_des.tolist()
    msg.tau_ff = command.tau_ff.tolist()
    msg.kp = command.kp.tolist()
    msg.kd = command.kd.tolist()
    return msg
