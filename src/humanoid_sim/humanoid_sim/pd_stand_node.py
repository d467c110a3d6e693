"""A minimal joint-PD controller node: holds a named pose, answering every state in lock-step.

Not the robot's controller (that is the WBIC); it exists to drive the sim in tests and in the
sim benchmark, and as the smallest example of the lock-step contract: answer each RobotState
with one JointCommand carrying the same control_tick.
"""
import numpy as np
from humanoid_msgs.msg import JointCommand, RobotState
from rclpy.node import Node

from humanoid_description import graph
from humanoid_description.joints import JOINT_NAMES, LEG_JOINTS
from humanoid_description.parameters import ParameterSet, Spec
from humanoid_description.poses import POSE_LEG_FLEXION, pose_joint_positions


def parameter_specs():
    """The Spec of every pd_stand_node parameter (config/pd_stand.yaml holds the values)."""
    # 1000 N m/rad, 50 N m s/rad: the WBIC's joint gain bounds (humanoid_wbic.config).
    return {'pose': Spec('pose held', choices=tuple(POSE_LEG_FLEXION)),
            'leg_kp': Spec('leg joint stiffness, N m/rad', 0.0, 1000.0),
            'leg_kd': Spec('leg joint damping, N m s/rad', 0.0, 50.0),
            'arm_kp': Spec('arm joint stiffness, N m/rad', 0.0, 1000.0),
            'arm_kd': Spec('arm joint damping, N m s/rad', 0.0, 50.0)}


class PdStandNode(Node):
    """Joint PD to a pose; gains per leg and arm joint are parameters."""

    def __init__(self):
        super().__init__('pd_stand_node')
        # config/pd_stand.yaml's values, each checked when set.
        self.params = ParameterSet(self, 'pd_stand.yaml', parameter_specs())
        self.command_pub = self.create_publisher(JointCommand, graph.JOINT_COMMAND,
                                                 graph.stream_qos())
        self.create_subscription(RobotState, graph.ROBOT_STATE, self._on_state,
                                 graph.stream_qos())

    def _gains(self):
        leg = np.array([name.split('_', 1)[1] in LEG_JOINTS for name in JOINT_NAMES])
        value = self.params
        kp = np.where(leg, value['leg_kp'], value['arm_kp'])
        kd = np.where(leg, value['leg_kd'], value['arm_kd'])
        return kp, kd

    def _on_state(self, state):
        kp, kd = self._gains()
        command = JointCommand()
        command.header.stamp = state.header.stamp
        command.control_tick = state.control_tick
        command.source = 'pd_stand'
        command.name = list(JOINT_NAMES)
        command.q_des = pose_joint_positions(self.params['pose']).tolist()
        command.qd_des = [0.0] * len(JOINT_NAMES)
        command.tau_ff = [0.0] * len(JOINT_NAMES)
        command.kp = kp.tolist()
        command.kd = kd.tolist()
        self.command_pub.publish(command)


def main(args=None):
    graph.run_node(PdStandNode, args, executor_kind='events')


if __name__ == '__main__':
    main()
