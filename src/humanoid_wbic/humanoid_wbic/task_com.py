"""Centre-of-mass position task (priority 3 in stance).

J = Jcom (Pinocchio, from computeAllTerms); J̇ q̇ = (Ȧ_G q̇)_linear / m (m r̈ = ḣ_G,linear).
e = r_des − r, ẍ^cmd = r̈_des + K_p e + K_d (ṙ_des − ṙ).
"""
import numpy as np

from humanoid_wbic.task_base import Task


class ComPositionTask(Task):
    """CoM position in the world."""

    name = 'com_position'

    def __init__(self, kp=0.0, kd=0.0):
        super().__init__(3, kp, kd)
        self.position_desired = np.zeros(3)
        self.velocity_desired_ref = np.zeros(3)
        self.acceleration_desired = np.zeros(3)

    def set_reference(self, position, velocity=None, acceleration=None):
        self.position_desired = self._reference(position, 3, 'com_des')
        self.velocity_desired_ref = (np.zeros(3) if velocity is None else
                                     self._reference(velocity, 3, 'com_vel_des'))
        self.acceleration_desired = (np.zeros(3) if acceleration is None else
                                     self._reference(acceleration, 3, 'com_acc_des'))

    def _update_jacobian(self, dyn):
        self.jacobian = dyn.com_jacobian

    def _update_drift(self, dyn):
        self.drift = dyn.centroidal_drift[:3] / dyn.mass

    def _update_command(self, dyn):
        self.position_error = self.position_desired - dyn.com
        self.velocity_desired = self.velocity_desired_ref
        self.acceleration_command = (self.acceleration_desired + self.kp * self.position_error
                                     + self.kd * (self.velocity_desired_ref - dyn.com_velocity))
