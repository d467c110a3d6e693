"""Centroidal momentum task (priority 2): centroidal angular velocity ω_G = I_G⁻¹ h_G.

J_CM = I_CM⁻¹ A_CM (the paper's [29]), with A_CM the angular rows of Pinocchio's centroidal
map A_G and I_CM the rotational part of the composite rigid-body inertia I_G at the CoM.
J̇_CM q̇ ≈ I_CM⁻¹ (Ȧ_G q̇)_angular: the term −I_CM⁻¹ İ_CM ω_G is dropped (İ_CM needs a second
pass and is small at the slow inertia changes of a humanoid whose mass sits in the torso).

Feedback, as the paper says: centroidal angular velocity tracking only, no orientation error:
e = 0 (the Δq recursion then keeps the lower tasks from moving the centroidal "angle"),
ẋ^des = ω_G^des, ẍ^cmd = ω̇_G^des + K_d (ω_G^des − ω_G). kp is unused.
"""
import numpy as np

from humanoid_wbic.task_base import Task


class CentroidalMomentumTask(Task):
    """Centroidal angular velocity task; reference as angular momentum h_G (kg m²/s)."""

    name = 'centroidal_momentum'

    def __init__(self, kd=0.0):
        super().__init__(3, 0.0, kd)
        self.momentum_desired = np.zeros(3)
        self.momentum_rate_desired = np.zeros(3)
        self.angular_velocity = np.zeros(3)

    def set_reference(self, angular_momentum=None, angular_momentum_rate=None):
        """Desired centroidal angular momentum and its rate (world axes, about the CoM)."""
        self.momentum_desired = (np.zeros(3) if angular_momentum is None else
                                 self._reference(angular_momentum, 3, 'h_des'))
        self.momentum_rate_desired = (np.zeros(3) if angular_momentum_rate is None else
                                      self._reference(angular_momentum_rate, 3, 'h_dot_des'))

    def _update_jacobian(self, dyn):
        self._inertia_inv = np.linalg.inv(dyn.centroidal_inertia)
        self.jacobian = self._inertia_inv @ dyn.centroidal_map[3:]

    def _update_drift(self, dyn):
        self.drift = self._inertia_inv @ dyn.centroidal_drift[3:]

    def _update_command(self, dyn):
        self.angular_velocity = self.jacobian @ dyn.v
        omega_des = self._inertia_inv @ self.momentum_desired
        self.position_error = np.zeros(3)
        self.velocity_desired = omega_des
        self.acceleration_command = (self._inertia_inv @ self.momentum_rate_desired
                                     + self.kd * (omega_des - self.angular_velocity))
