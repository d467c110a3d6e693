"""Symbolic kinematics of the one URDF as small casadi.Function factories (no ROS).

Everything is built from ``humanoid_description.model.urdf_path()`` with adam-robotics; nothing
is written by hand except the base-orientation parameterisation.

Conventions
-----------
* Planner configuration q = [p (3), alpha (3), s (16)]: base origin in world, three angles of a
  minimal orientation parameterisation (below), joint angles in JOINT_NAMES order.
* Planner velocity qd = [pd (3), alphad (3), sd (16)]: world velocity of the base origin, the
  angle rates, the joint rates. Backward-Euler continuity q_k = q_{k-1} + dt qd_k is then linear.
* adam's velocity is "mixed": [pd, omega_world, sd]; omega_world = E(alpha) alphad.
* Orientation: R = R_a1(alpha_1) R_a2(alpha_2) R_a3(alpha_3) for an axis sequence a1 a2 a3 chosen
  per motion with the motion's main axis FIRST: 'yxz' for flips (pitch first), 'zyx' for spins and
  jumps (yaw first). The set is singular only where the middle angle is +-pi/2; the main angle
  may wind through +-2 pi freely and the motions keep the two other angles small, so the
  singularity is never visited (the planner bounds the two secondary angles to +-1 rad).
"""

import sys
import types

import casadi as cs
import numpy as np
from humanoid_description.joints import CONTACT_NAMES, JOINT_NAMES, leg_joint_indices
from humanoid_description.model import urdf_path

NQ = 6 + len(JOINT_NAMES)
NJ = len(JOINT_NAMES)
NC = len(CONTACT_NAMES)
AXES = {'x': 0, 'y': 1, 'z': 2}
SEQUENCES = ('yxz', 'zyx')
# Leg joints of eq. (14) that are linearised about the reference (position in LEG_JOINTS order:
# hip yaw, hip ab/ad, ankle); hip pitch (2) and knee (3) stay exact.
LINEARISED_LEG_JOINTS = (0, 1, 4)
# Contacts of each leg, in CONTACT_NAMES order.
LEG_CONTACTS = {'left': (0, 1), 'right': (2, 3)}


def import_kindyn():
    """adam.casadi.KinDynComputations.

    adam 0.5's ``adam.casadi`` package also imports its inverse-kinematics helper, which needs
    ``liecasadi``; that package is not in the venv and is not used here. If it is missing, a
    placeholder module is registered before the import (its SO3/SE3 are None: any use of adam's
    IK fails loudly, nothing else is affected).
    """
    try:
        from adam.casadi import KinDynComputations
    except ModuleNotFoundError as error:
        if error.name != 'liecasadi':
            raise
        stub = types.ModuleType('liecasadi')
        stub.SO3 = stub.SE3 = None
        sys.modules['liecasadi'] = stub
        from adam.casadi import KinDynComputations
    return KinDynComputations


def axis_rotation(axis, angle):
    """3x3 rotation about a principal axis ('x', 'y' or 'z'); casadi or numpy angle."""
    c, s = cs.cos(angle), cs.sin(angle)
    if axis == 'x':
        return cs.vertcat(cs.horzcat(1, 0, 0), cs.horzcat(0, c, -s), cs.horzcat(0, s, c))
    if axis == 'y':
        return cs.vertcat(cs.horzcat(c, 0, s), cs.horzcat(0, 1, 0), cs.horzcat(-s, 0, c))
    if axis == 'z':
        return cs.vertcat(cs.horzcat(c, -s, 0), cs.horzcat(s, c, 0), cs.horzcat(0, 0, 1))
    raise ValueError(f'axis must be x, y or z, not {axis!r}')


def _check_sequence(sequence):
    if sequence not in SEQUENCES:
        raise ValueError(f'orientation sequence must be one of {SEQUENCES}, not {sequence!r}')


def rotation_function(sequence):
    """casadi.Function R(alpha) = R_a1 R_a2 R_a3 for the axis sequence (e.g. 'yxz')."""
    _check_sequence(sequence)
    alpha = cs.SX.sym('alpha', 3)
    rot = cs.SX.eye(3)
    for index, axis in enumerate(sequence):
        rot = cs.mtimes(rot, axis_rotation(axis, alpha[index]))
    return cs.Function(f'rotation_{sequence}', [alpha], [rot], ['alpha'], ['R'])


def angular_velocity_function(sequence):
    """casadi.Function omega_world(alpha, alphad) = e1 a1d + R1 e2 a2d + R1 R2 e3 a3d."""
    _check_sequence(sequence)
    alpha = cs.SX.sym('alpha', 3)
    rate = cs.SX.sym('alphad', 3)
    omega = cs.SX.zeros(3)
    rot = cs.SX.eye(3)
    for index, axis in enumerate(sequence):
        unit = cs.SX.zeros(3)
        unit[AXES[axis]] = 1.0
        omega += cs.mtimes(rot, unit) * rate[index]
        rot = cs.mtimes(rot, axis_rotation(axis, alpha[index]))
    return cs.Function(f'omega_{sequence}', [alpha, rate], [omega], ['alpha', 'alphad'],
                       ['omega'])


def rotation_matrix(sequence, alpha):
    """Numeric 3x3 rotation of angles ``alpha`` (3,) in ``sequence``."""
    return np.array(rotation_function(sequence)(np.asarray(alpha, dtype=float)))


def rotation_to_angles(sequence, rot):
    """The angles (3,) in ``sequence`` of a numeric 3x3 rotation (rotation_matrix's inverse;
    the middle angle within +-pi/2)."""
    from scipy.spatial.transform import Rotation
    _check_sequence(sequence)
    # Upper case: intrinsic axes, R = R_a1 R_a2 R_a3 as rotation_function builds it.
    return Rotation.from_matrix(np.asarray(rot, dtype=float)).as_euler(sequence.upper())


def quaternion_to_rotation(quat_xyzw):
    """Numeric 3x3 rotation of a unit quaternion (x, y, z, w)."""
    from scipy.spatial.transform import Rotation
    return Rotation.from_quat(np.asarray(quat_xyzw, dtype=float)).as_matrix()


def rotation_to_quaternion_xyzw(rot):
    """Unit quaternion (x, y, z, w) of a rotation matrix (Shepperd's method)."""
    rot = np.asarray(rot, dtype=float)
    trace = np.trace(rot)
    if trace > 0.0:
        w4 = 2.0 * np.sqrt(1.0 + trace)
        quat = [(rot[2, 1] - rot[1, 2]) / w4, (rot[0, 2] - rot[2, 0]) / w4,
                (rot[1, 0] - rot[0, 1]) / w4, w4 / 4.0]
    else:
        i = int(np.argmax(np.diag(rot)))
        j, k = (i + 1) % 3, (i + 2) % 3
        s4 = 2.0 * np.sqrt(1.0 + rot[i, i] - rot[j, j] - rot[k, k])
        quat = [0.0, 0.0, 0.0, (rot[k, j] - rot[j, k]) / s4]
        quat[i] = s4 / 4.0
        quat[j] = (rot[j, i] + rot[i, j]) / s4
        quat[k] = (rot[k, i] + rot[i, k]) / s4
    quat = np.array(quat)
    quat /= np.linalg.norm(quat)
    return quat if quat[3] >= 0.0 else -quat


class RobotKinematics:
    """casadi.Function factories of the robot for one orientation sequence.

    Every factory returns an SX Function of the planner's (q, qd) so that the NLP builder can
    ``map`` it over the knots. Built once per sequence (a few tenths of a second).
    """

    def __init__(self, sequence):
        _check_sequence(sequence)
        self.sequence = sequence
        kindyn_class = import_kindyn()
        self._kindyn = kindyn_class(urdf_path(), list(JOINT_NAMES))
        if self._kindyn.NDoF != NJ:
            raise ValueError(f'adam sees {self._kindyn.NDoF} joints, expected {NJ}')
        self.mass = float(self._kindyn.get_total_mass())
        self._rot = rotation_function(sequence)
        self._omega = angular_velocity_function(sequence)
        self._q = cs.SX.sym('q', NQ)
        self._qd = cs.SX.sym('qd', NQ)

    # ---- helpers ------------------------------------------------------------------------

    def _base_transform(self, q):
        rot = self._rot(q[3:6])
        top = cs.horzcat(rot, q[0:3])
        return cs.vertcat(top, cs.horzcat(0, 0, 0, 1))

    def rotation(self):
        """R(alpha) Function."""
        return self._rot

    def angular_velocity(self):
        """omega_world(alpha, alphad) Function."""
        return self._omega

    def mixed_velocity_function(self):
        """nu(q, qd) = [pd, omega_world, sd]: adam's mixed velocity of the planner's qd."""
        q, qd = self._q, self._qd
        nu = cs.vertcat(qd[0:3], self._omega(q[3:6], qd[3:6]), qd[6:])
        return cs.Function('mixed_velocity', [q, qd], [nu], ['q', 'qd'], ['nu'])

    # ---- eq. (9)-(10) ---------------------------------------------------------------------

    def com_function(self):
        """r = gamma_CoM(q), eq. (10)."""
        q = self._q
        com = self._kindyn.CoM_position_fun()(self._base_transform(q), q[6:])
        return cs.Function('com', [q], [com], ['q'], ['r'])

    def contact_function(self):
        """c = [gamma_c1(q); ...; gamma_c4(q)] (12,), eq. (10): the four URDF contact frames."""
        q = self._q
        transform = self._base_transform(q)
        points = []
        for name in CONTACT_NAMES:
            pose = self._kindyn.forward_kinematics_fun(name)(transform, q[6:])
            points.append(pose[0:3, 3])
        return cs.Function('contacts', [q], [cs.vertcat(*points)], ['q'], ['c'])

    def frame_height_function(self, frames):
        """z of the origins of the named URDF frames (len(frames),) in world."""
        q = self._q
        transform = self._base_transform(q)
        heights = [self._kindyn.forward_kinematics_fun(name)(transform, q[6:])[2, 3]
                   for name in frames]
        return cs.Function('frame_heights', [q], [cs.vertcat(*heights)], ['q'], ['z'])

    def frame_points_function(self, frame, offsets):
        """World positions (3, len(offsets)) of points fixed in a URDF frame (offsets in it)."""
        q = self._q
        pose = self._kindyn.forward_kinematics_fun(frame)(self._base_transform(q), q[6:])
        points = [pose[0:3, 3] + cs.mtimes(pose[0:3, 0:3], cs.DM(offset)) for offset in offsets]
        return cs.Function('frame_points', [q], [cs.horzcat(*points)], ['q'], ['p'])

    def base_frame_position_function(self, frames):
        """Origins of the named URDF frames in the base frame, (3, len(frames)), from the joints."""
        q = self._q
        base = cs.SX.eye(4)
        points = [self._kindyn.forward_kinematics_fun(name)(base, q[6:])[0:3, 3]
                  for name in frames]
        return cs.Function('base_frame_positions', [q], [cs.horzcat(*points)], ['q'], ['p'])

    def cam_function(self):
        """h = A_CAM(q) qd, eq. (9): angular rows of adam's centroidal momentum matrix."""
        q, qd = self._q, self._qd
        cmm = self._kindyn.centroidal_momentum_matrix_fun()(self._base_transform(q), q[6:])
        nu = self.mixed_velocity_function()(q, qd)
        return cs.Function('cam', [q, qd], [cs.mtimes(cmm[3:6, :], nu)], ['q', 'qd'], ['h'])

    # ---- eq. (14) -------------------------------------------------------------------------

    def _base_frame_leg_jacobians(self, joints):
        """Per contact, the 3x5 base-frame Jacobian of the point wrt its leg's joints."""
        identity = cs.SX.eye(4)
        jacobians = []
        for side in ('left', 'right'):
            columns = [6 + j for j in leg_joint_indices(side)]
            for contact in LEG_CONTACTS[side]:
                full = self._kindyn.jacobian_fun(CONTACT_NAMES[contact])(identity, joints)
                jacobians.append(full[0:3, columns])
        return jacobians

    def approximate_torque_function(self):
        """tau_legs(q, q_ref, f) (10,): eq. (14) with the partial linearisation.

        tau_j ~ -S_j sum_i J_c,i^T f_i. The world-frame joint columns of J_c,i are R(alpha)
        J_b,i(s) with J_b,i the base-frame point Jacobian of its leg; R stays exact. J_b,i is
        expanded to first order in hip yaw, hip ab/ad and ankle about the reference angles
        (q_ref's), with hip pitch and knee exact:
        J_b(s) ~ J_b(s*) + sum_{j in {yaw, abad, ankle}} dJ_b/ds_j(s*) (s_j - s_ref_j), where s*
        is s with those three replaced by their reference. Output: left leg 5 then right leg 5
        (hip yaw to ankle), N m.
        """
        q = self._q
        q_ref = cs.SX.sym('q_ref', NQ)
        force = cs.SX.sym('f', 3 * NC)
        joints = q[6:]
        mixed = []
        lin_indices = []
        for side in ('left', 'right'):
            legs = leg_joint_indices(side)
            lin_indices += [legs[i] for i in LINEARISED_LEG_JOINTS]
        star = cs.SX.sym('s_star', NJ)
        jac_star = self._base_frame_leg_jacobians(star)
        rot_t = self._rot(q[3:6]).T
        for index in range(NJ):
            mixed.append(q_ref[6 + index] if index in lin_indices else joints[index])
        mixed = cs.vertcat(*mixed)
        torques = []
        for leg_index, side in enumerate(('left', 'right')):
            legs = leg_joint_indices(side)
            tau = cs.SX.zeros(5)
            for slot, contact in enumerate(LEG_CONTACTS[side]):
                jac = jac_star[2 * leg_index + slot]
                approx = cs.substitute(jac, star, mixed)
                for lin in LINEARISED_LEG_JOINTS:
                    joint = legs[lin]
                    derivative = cs.substitute(cs.jacobian(cs.vec(jac), star[joint]), star,
                                               mixed)
                    approx += cs.reshape(derivative, 3, 5) * (joints[joint] - q_ref[6 + joint])
                local_force = cs.mtimes(rot_t, force[3 * contact:3 * contact + 3])
                tau -= cs.mtimes(approx.T, local_force)
            torques.append(tau)
        return cs.Function('tau_aakd', [q, q_ref, force], [cs.vertcat(*torques)],
                           ['q', 'q_ref', 'f'], ['tau_legs'])


def leg_joint_order():
    """Joint indices (JOINT_NAMES order) of the 10 rows of approximate_torque_function."""
    return leg_joint_indices('left') + leg_joint_indices('right')
