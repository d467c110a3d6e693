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
from humanoid_description.poses import POSE_LEG_FLEXION, pose_joint_positions


class PdStandNode(Node):
    """Joint PD to a pose; gains per leg and arm joint are parameters."""

    def __init__(self):
        super().__init__('pd_stand_node')
        self.declare_parameter('pose', 'stand')
        self.declare_parameter('leg_kp', 300.0)
        self.declare_parameter('leg_kd', 6.0)
        self.declare_parameter('arm_kp', 20.0)
        self.declare_parameter('arm_kd', 0.5)
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self.command_pub = self.create_publisher(JointCommand, graph.JOINT_COMMAND,
                                                 graph.stream_qos())
        self.create_subscription(RobotState, graph.ROBOT_STATE, self._on_state,
                                 graph.stream_qos())

    def _on_set_parameters(self, parameters):
        from rcl_interfaces.msg import SetParametersResult
        for p in parameters:
            if p.name == 'pose' and p.value not in POSE_LEG_FLEXION:
                return SetParametersResult(successful=False, reason=f'unknown pose {p.value}')
            if p.name.endswith(('_kp', '_kd')) and p.value < 0.0:
                return SetParametersResult(successful=False, reason=f'{p.name} must be >= 0')
        return SetParametersResult(successful=True)

    def _gains(self):
        leg = np.array([name.split('_', 1)[1] in LEG_JOINTS for name in JOINT_NAMES])
        value = self.get_parameter
        kp = np.where(leg, value('leg_kp').value, value('arm_kp').value)
        kd = np.where(leg, value('leg_kd').value, value('arm_kd').value)
        return kp, kd

    def _on_state(self, state):
        kp, kd = self._gains()
        command = JointCommand()
        command.header.stamp = state.header.stamp
        command.control_tick = state.control_tick
        command.source = 'pd_stand'
        command.name = list(JOINT_NAMES)
        command.q_des = pose_joint_positions(self.get_parameter('pose').value).tolist()
        command.qd_des = [0.0] * len(JOINT_NAMES)
        command.tau_ff = [0.0] * len(JOINT_NAMES)
        command.kp = kp.tolist()
        command.kd = kd.tolist()
        self.command_pub.publish(command)


def main(args=None):
    graph.run_node(PdStandNode, args)


if __name__ == '__main__':
    main()
