"""Joint posture task (last priority): all actuated joints, J = [0 I], J̇ q̇ = 0."""
import numpy as np

from humanoid_description.joints import NUM_JOINTS
from humanoid_wbic.task_base import Task


class JointPostureTask(Task):
    """Joint positions (project joint order)."""

    name = 'joint_posture'

    def __init__(self, nv, kp=0.0, kd=0.0):
        super().__init__(NUM_JOINTS, kp, kd)
        self.jacobian = np.zeros((NUM_JOINTS, nv))
        self.jacobian[:, nv - NUM_JOINTS:] = np.eye(NUM_JOINTS)
        self.position_desired = np.zeros(NUM_JOINTS)
        self.velocity_desired_ref = np.zeros(NUM_JOINTS)
        self.acceleration_desired = np.zeros(NUM_JOINTS)

    def set_reference(self, position, velocity=None, acceleration=None):
        self.position_desired = self._reference(position, NUM_JOINTS, 'joint_des')
        self.velocity_desired_ref = (np.zeros(NUM_JOINTS) if velocity is None else
                                     self._reference(velocity, NUM_JOINTS, 'joint_vel_des'))
        self.acceleration_desired = (np.zeros(NUM_JOINTS) if acceleration is None else
                                     self._reference(acceleration, NUM_JOINTS, 'joint_acc_des'))

    def _update_jacobian(self, dyn):
        pass  # constant

    def _update_drift(self, dyn):
        self.drift = np.zeros(NUM_JOINTS)

    def _update_command(self, dyn):
        self.position_error = self.position_desired - dyn.joint_positions
        self.velocity_desired = self.velocity_desired_ref
        self.acceleration_command = (self.acceleration_desired + self.kp * self.position_error
                                     + self.kd * (self.velocity_desired_ref
                                                  - dyn.joint_velocities))
