"""Rotation helpers for the landing MPC: ZYX Euler angles, world angular velocity, SO(3).

Conventions, used by every module of this package:

* Euler angles are ``[roll, pitch, yaw]`` (phi, theta, psi) of the ZYX (yaw-pitch-roll)
  sequence, ``R = Rz(yaw) @ Ry(pitch) @ Rx(roll)``; ``R`` maps body coordinates to world
  coordinates.
* Angular velocity ``omega`` is expressed in the world frame (as in eq. (15)-(19) of the paper).

With world-frame ``omega`` the exact map from ``omega`` to Euler rates depends on pitch and
yaw only (not on roll):

    omega = T(theta, psi) @ Theta_dot,   T = [Rz Ry e_x | Rz e_y | e_z]

and it is singular at pitch = +-pi/2 (gimbal lock).
"""

import numpy as np

SPATIAL_DIM = 3
ROLL, PITCH, YAW = 0, 1, 2

# Beyond this |pitch| the Euler-rate map 1/cos(pitch) exceeds ~5.9 and the linearisation of
# the MPC is meaningless; a body pitched this far at landing is falling, not landing.
MAX_ABS_PITCH_RAD = 1.4


def _as_vector3(value, name):
    vector = np.asarray(value, dtype=float)
    if vector.shape != (SPATIAL_DIM,):
        raise ValueError(f'{name} must have shape ({SPATIAL_DIM},), not {vector.shape}')
    if not np.all(np.isfinite(vector)):
        raise ValueError(f'{name} must be finite, got {vector}')
    return vector


def wrap_angle(angle):
    """Angle(s) wrapped to [-pi, pi)."""
    return (np.asarray(angle, dtype=float) + np.pi) % (2.0 * np.pi) - np.pi


def skew(vector):
    """The cross-product matrix [v]x, so that skew(a) @ b == np.cross(a, b)."""
    x, y, z = _as_vector3(vector, 'vector')
    return np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])


def rotation_x(angle):
    """Rotation about the x axis by ``angle`` (rad)."""
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def rotation_y(angle):
    """Rotation about the y axis by ``angle`` (rad)."""
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def rotation_z(angle):
    """Rotation about the z axis by ``angle`` (rad)."""
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def euler_zyx_to_rotation(euler):
    """Body-to-world rotation ``Rz(yaw) Ry(pitch) Rx(roll)`` of ``euler = [roll, pitch, yaw]``."""
    roll, pitch, yaw = _as_vector3(euler, 'euler')
    return rotation_z(yaw) @ rotation_y(pitch) @ rotation_x(roll)


def rotation_to_euler_zyx(rotation, near=None):
    """ZYX Euler angles ``[roll, pitch, yaw]`` of a body-to-world rotation matrix.

    Pitch is in [-pi/2, pi/2]. If ``near`` (Euler angles) is given, roll and yaw are shifted by
    multiples of 2 pi to lie within pi of it, so that a trajectory of angles stays continuous.
    """
    rotation = np.asarray(rotation, dtype=float)
    if rotation.shape != (SPATIAL_DIM, SPATIAL_DIM) or not np.all(np.isfinite(rotation)):
        raise ValueError(f'rotation must be a finite 3x3 matrix, got shape {rotation.shape}')
    pitch = np.arcsin(np.clip(-rotation[2, 0], -1.0, 1.0))
    roll = np.arctan2(rotation[2, 1], rotation[2, 2])
    yaw = np.arctan2(rotation[1, 0], rotation[0, 0])
    euler = np.array([roll, pitch, yaw])
    if near is not None:
        near = _as_vector3(near, 'near')
        for axis in (ROLL, YAW):
            euler[axis] = near[axis] + wrap_angle(euler[axis] - near[axis])
    return euler


def world_rate_to_euler_rate(euler):
    """The matrix ``T(Theta)^-1`` with ``Theta_dot = T^-1 @ omega_world`` (exact, ZYX).

    Raises ValueError when |pitch| exceeds MAX_ABS_PITCH_RAD (near gimbal lock).
    """
    _, pitch, yaw = _as_vector3(euler, 'euler')
    if abs(pitch) > MAX_ABS_PITCH_RAD:
        raise ValueError(
            f'pitch {pitch:.3f} rad is beyond +-{MAX_ABS_PITCH_RAD} rad: the ZYX Euler map is '
            'near its singularity and the lumped-mass linearisation is not valid')
    cos_pitch, tan_pitch = np.cos(pitch), np.tan(pitch)
    cos_yaw, sin_yaw = np.cos(yaw), np.sin(yaw)
    return np.array([
        [cos_yaw / cos_pitch, sin_yaw / cos_pitch, 0.0],
        [-sin_yaw, cos_yaw, 0.0],
        [cos_yaw * tan_pitch, sin_yaw * tan_pitch, 1.0],
    ])


def rotation_exp(rotation_vector):
    """Rotation matrix of a rotation vector (axis times angle), by Rodrigues' formula."""
    rotation_vector = _as_vector3(rotation_vector, 'rotation_vector')
    angle = float(np.linalg.norm(rotation_vector))
    cross = skew(rotation_vector)
    if angle < 1e-9:
        # Second-order Taylor expansion: exact to round-off for such small angles.
        return np.eye(SPATIAL_DIM) + cross + 0.5 * cross @ cross
    return (np.eye(SPATIAL_DIM) + np.sin(angle) / angle * cross
            + (1.0 - np.cos(angle)) / angle**2 * cross @ cross)


def rotation_angle_between(rotation_a, rotation_b):
    """The angle (rad, in [0, pi]) of the relative rotation ``rotation_a^T rotation_b``."""
    relative = np.asarray(rotation_a, dtype=float).T @ np.asarray(rotation_b, dtype=float)
    return float(np.arccos(np.clip(0.5 * (np.trace(relative) - 1.0), -1.0, 1.0)))
