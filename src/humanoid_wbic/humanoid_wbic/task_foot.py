"""Point position task of a frame (swing foot: a contact point planned out of contact).

J: linear rows of the frame's LWA Jacobian; J̇ q̇: linear rows of getFrameJacobianTimeVariation
times q̇ (the classical acceleration of the point at q̈ = 0).
"""
import numpy as np

from humanoid_wbic.task_base import Task


class FramePositionTask(Task):
    """World position of a frame's origin."""

    name = 'frame_position'

    def __init__(self, dyn, frame, kp=0.0, kd=0.0):
        super().__init__(3, kp, kd)
        self.name = f'position_{frame}'
        self.frame_id = dyn.frame_id(frame)
        self.position_desired = np.zeros(3)
        self.velocity_desired_ref = np.zeros(3)
        self.acceleration_desired = np.zeros(3)

    def set_reference(self, position, velocity=None, acceleration=None):
        self.position_desired = self._reference(position, 3, 'position_des')
        self.velocity_desired_ref = (np.zeros(3) if velocity is None else
                                     self._reference(velocity, 3, 'velocity_des'))
        self.acceleration_desired = (np.zeros(3) if acceleration is None else
                                     self._reference(acceleration, 3, 'acceleration_des'))

    def _update_jacobian(self, dyn):
        self.jacobian = dyn.frame_jacobian(self.frame_id)[:3].copy()

    def _update_drift(self, dyn):
        self.drift = dyn.frame_jacobian_drift(self.frame_id)[:3]

    def _update_command(self, dyn):
        position = dyn.frame_placement(self.frame_id).translation
        velocity = self.jacobian @ dyn.v
        self.position_error = self.position_desired - position
        self.velocity_desired = self.velocity_desired_ref
        self.acceleration_command = (self.acceleration_desired + self.kp * self.position_error
                                     + self.kd * (self.velocity_desired_ref - velocity))
