"""Body orientation task (priority 1 in take-off and landing): the base frame's orientation.

x: orientation of the base in the world; ẋ: base angular velocity in world axes (LWA angular
rows of the base frame Jacobian); J̇ q̇ from getFrameJacobianTimeVariation (zero for a free-flyer
root, kept for generality). e = log3(R_des Rᵀ) (world axes).
The reference comes from the plan in take-off and from the MPC in landing; in stand it is
upright with the present yaw.
"""
import numpy as np
import pinocchio as pin

from humanoid_wbic.task_base import Task

_IDENTITY = np.eye(3)
_IDENTITY.flags.writeable = False


class BodyOrientationTask(Task):
    """Orientation of a frame (default the base); reference: rotation matrix, ω, ω̇ (world)."""

    name = 'body_orientation'

    def __init__(self, dyn, frame='base', kp=0.0, kd=0.0):
        super().__init__(3, kp, kd)
        self.frame_id = dyn.frame_id(frame)
        self.rotation_desired = np.eye(3)
        self.angular_velocity_desired = np.zeros(3)
        self.angular_acceleration_desired = np.zeros(3)

    def set_reference(self, rotation, angular_velocity=None, angular_acceleration=None):
        """rotation: 3x3 world rotation of the frame; velocities in world axes."""
        rotation = np.asarray(rotation, dtype=float)
        if rotation.shape != (3, 3) or not np.isfinite(rotation).all():
            raise ValueError('rotation must be a finite 3x3 matrix')
        if np.abs(rotation @ rotation.T - _IDENTITY).max() > 1e-6:
            raise ValueError('rotation is not orthonormal')
        self.rotation_desired = rotation.copy()
        self.angular_velocity_desired = (np.zeros(3) if angular_velocity is None else
                                         self._reference(angular_velocity, 3, 'omega_des'))
        self.angular_acceleration_desired = (
            np.zeros(3) if angular_acceleration is None else
            self._reference(angular_acceleration, 3, 'omega_dot_des'))

    def _update_jacobian(self, dyn):
        self.jacobian = dyn.frame_jacobian(self.frame_id)[3:].copy()

    def _update_drift(self, dyn):
        self.drift = dyn.frame_jacobian_drift(self.frame_id)[3:]

    def _update_command(self, dyn):
        rotation = dyn.frame_placement(self.frame_id).rotation
        self.position_error = pin.log3(self.rotation_desired @ rotation.T)
        omega = self.jacobian @ dyn.v
        self.velocity_desired = self.angular_velocity_desired
        self.acceleration_command = (self.angular_acceleration_desired
                                     + self.kp * self.position_error
                                     + self.kd * (self.angular_velocity_desired - omega))
