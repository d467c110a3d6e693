"""humanoid_msgs messages -> the phase machine's inputs (duck-typed, no ROS import)."""
import numpy as np

from humanoid_description.robot_state import stamp_seconds, vec3
from humanoid_executive.phase_machine import PhaseInputs


def phase_inputs_from_msg(msg, now, surface_height=0.0, mpc_time=None):
    """PhaseInputs of the latest RobotState ``msg`` (None: none yet) at sim time ``now``."""
    if msg is None:
        return PhaseInputs(time=now, state_time=None)
    o, twist = msg.base_pose.orientation, msg.base_twist
    return PhaseInputs(
        time=now, state_time=stamp_seconds(msg.header.stamp), contacts=tuple(msg.foot_contact),
        torso_up_z=1.0 - 2.0 * (o.x * o.x + o.y * o.y),
        base_height=msg.base_pose.position.z - surface_height,
        linear_speed=float(np.linalg.norm(vec3(twist.linear))),
        angular_speed=float(np.linalg.norm(vec3(twist.angular))),
        non_foot_contact=bool(msg.non_foot_contact),
        non_foot_bodies=tuple(msg.non_foot_contact_bodies), mpc_time=mpc_time,
        normal_forces=tuple(float(f) for f in msg.foot_normal_force))
