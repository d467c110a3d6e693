"""A humanoid_msgs/RobotState read alike by every node that acts on it: its stamp and whether
it is well formed (the WBIC and the executive refuse the same states).

Duck-typed (no ROS import): any object with the message's fields.
"""
import numpy as np

from humanoid_description.joints import NUM_CONTACTS, NUM_JOINTS


def stamp_seconds(stamp):
    return float(stamp.sec) + 1e-9 * float(stamp.nanosec)


def vec3(v):
    return [v.x, v.y, v.z]


def robot_state_problem(msg):
    """'' if a RobotState is well formed (array lengths, finite numbers, a unit base
    quaternion), else what is wrong with it."""
    if len(msg.joint_position) != NUM_JOINTS or len(msg.joint_velocity) != NUM_JOINTS:
        return f'needs {NUM_JOINTS} joint positions and velocities'
    if len(msg.foot_contact) != NUM_CONTACTS or len(msg.foot_normal_force) != NUM_CONTACTS:
        return f'needs {NUM_CONTACTS} foot contacts and normal forces'
    pose, twist = msg.base_pose, msg.base_twist
    quat = [pose.orientation.x, pose.orientation.y, pose.orientation.z, pose.orientation.w]
    values = np.concatenate([vec3(pose.position), quat, vec3(twist.linear),
                             vec3(twist.angular), msg.joint_position, msg.joint_velocity,
                             msg.foot_normal_force])
    if not np.all(np.isfinite(values)):
        return 'holds NaN or inf'
    # 0.01: the sim's quaternions are unit to rounding; a further one is no rotation.
    if abs(np.linalg.norm(quat) - 1.0) > 0.01:
        return f'base quaternion norm {np.linalg.norm(quat):.3f} is not 1'
    return ''
