"""Per-tick rigid-body quantities of the robot, computed once with Pinocchio and shared by the
contact constraint, every task and the reaction-force QP.

Conventions (those of humanoid_description): q = [base xyz, base quaternion xyzw, joints]
(nq = 23), v = [base linear (LOCAL), base angular (LOCAL), joints] (nv = 22). Every Jacobian
here is LOCAL_WORLD_ALIGNED (world axes, origin at the point), so contact forces, CoM and
orientation errors are all world-frame vectors.

Pinocchio calls per update: computeAllTerms (M, nle, joint Jacobians, CoM and its Jacobian,
centroidal map Ag, composite inertia Ig), computeJointJacobiansTimeVariation, dccrba (Ȧg), and
computeMinverse. Model and data are kept apart: ``RobotDynamics`` owns one data and reads one
model.
"""
import numpy as np
import pinocchio as pin

from humanoid_description.joints import CONTACT_NAMES, NUM_JOINTS

LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
NUM_BASE_DOF = 6
_STATE_SIZES = (3, 4, 3, 3, NUM_JOINTS, NUM_JOINTS)
_STATE_NAMES = ('base_position', 'base_quat', 'lin_vel', 'ang_vel', 'joint_position',
                'joint_velocity')


def state_from_world_twist(base_position, base_quat_xyzw, lin_vel_world, ang_vel_world,
                           joint_position, joint_velocity):
    """Pinocchio (q, v) from a world-frame base twist (as RobotState carries it).

    v_lin_local = Rᵀ v_world, ω_local = Rᵀ ω_world. Raises ValueError on a wrong size or a
    non-finite entry, or a quaternion far from unit norm.
    """
    parts = [np.asarray(x, dtype=float).ravel() for x in
             (base_position, base_quat_xyzw, lin_vel_world, ang_vel_world, joint_position,
              joint_velocity)]
    # One finiteness test of the whole state; the part at fault is looked for only on failure.
    if not (all(part.shape == (size,) for part, size in zip(parts, _STATE_SIZES))
            and np.isfinite(np.concatenate(parts)).all()):
        for part, size, name in zip(parts, _STATE_SIZES, _STATE_NAMES):
            if part.shape != (size,):
                raise ValueError(f'{name} must have {size} entries, not {part.shape}')
            if not np.isfinite(part).all():
                raise ValueError(f'{name} has a non-finite entry')
    pos, quat, lin, ang, qj, vj = parts
    norm = np.linalg.norm(quat)
    if abs(norm - 1.0) > 1e-3:
        raise ValueError(f'base quaternion norm {norm:.4f} is not 1')
    quat = quat / norm
    rot = pin.Quaternion(quat[3], quat[0], quat[1], quat[2]).toRotationMatrix()
    q = np.concatenate([pos, quat, qj])
    v = np.concatenate([rot.T @ lin, rot.T @ ang, vj])
    return q, v


class RobotDynamics:
    """Cache of M, A⁻¹, nle, CoM, centroidal terms and contact-point Jacobians for one (q, v).

    model: Pinocchio free-flyer model (with armature in model.armature; crba adds it to M).
    contact_frames: names of the point-contact frames, in contact order.
    """

    def __init__(self, model, contact_frames=CONTACT_NAMES):
        if model.nv != NUM_BASE_DOF + NUM_JOINTS:
            raise ValueError(f'model has nv {model.nv}, expected {NUM_BASE_DOF + NUM_JOINTS}')
        self.model = model
        self.data = model.createData()
        self._placement_data = model.createData()
        self._flight_data = model.createData()
        self.nv = model.nv
        self.contact_frames = tuple(contact_frames)
        self.contact_frame_ids = tuple(self.frame_id(name) for name in self.contact_frames)
        self.mass = float(sum(inertia.mass for inertia in model.inertias))
        self.q = pin.neutral(model)
        self.v = np.zeros(model.nv)
        self._valid = False
        # Pinocchio 3+ fills the whole of M and Minv; older versions only the upper triangle.
        pin.computeAllTerms(model, self.data, self.q, self.v)
        pin.computeMinverse(model, self.data, self.q)
        self._symmetrize = not (np.allclose(self.data.M, self.data.M.T)
                                and np.allclose(self.data.Minv, self.data.Minv.T))

    def frame_id(self, name):
        """Pinocchio frame id of a named frame; ValueError if the model has none."""
        if not self.model.existFrame(name):
            raise ValueError(f'no frame {name!r} in the model')
        return self.model.getFrameId(name)

    def update(self, q, v):
        """Compute every per-tick term at (q, v). Call once per control tick."""
        q = np.asarray(q, dtype=float)
        v = np.asarray(v, dtype=float)
        if q.shape != (self.model.nq,) or v.shape != (self.nv,):
            raise ValueError(f'q, v must have shapes ({self.model.nq},), ({self.nv},)')
        if not (np.isfinite(q).all() and np.isfinite(v).all()):
            raise ValueError('q or v has a non-finite entry')
        model, data = self.model, self.data
        self.q, self.v = q.copy(), v.copy()
        pin.computeAllTerms(model, data, q, v)
        pin.computeJointJacobiansTimeVariation(model, data, q, v)
        pin.updateFramePlacements(model, data)
        pin.dccrba(model, data, q, v)
        pin.computeMinverse(model, data, q)
        if self._symmetrize:
            self.mass_matrix = np.triu(data.M) + np.triu(data.M, 1).T
            self.mass_matrix_inv = np.triu(data.Minv) + np.triu(data.Minv, 1).T
        else:
            self.mass_matrix = data.M.copy()
            self.mass_matrix_inv = data.Minv.copy()
        self.nle = data.nle.copy()
        self.com = data.com[0].copy()
        self.com_velocity = data.vcom[0].copy()
        self.com_jacobian = data.Jcom.copy()
        self.centroidal_map = data.Ag.copy()            # rows: linear, angular (at the CoM)
        self.centroidal_drift = data.dAg @ v              # Ȧg q̇
        self.centroidal_momentum = self.centroidal_map @ v
        self.centroidal_inertia = data.Ig.inertia.copy()  # 3x3 rotational, at the CoM
        self.base_rotation = data.oMi[1].rotation.copy()
        self.base_position = data.oMi[1].translation.copy()
        self._valid = True

    def _check(self):
        if not self._valid:
            raise RuntimeError('RobotDynamics.update(q, v) has not been called')

    @property
    def joint_positions(self):
        return self.q[7:]

    @property
    def joint_velocities(self):
        return self.v[6:]

    def frame_jacobian(self, frame_id):
        """6 x nv LOCAL_WORLD_ALIGNED Jacobian of a frame (rows: linear, angular)."""
        self._check()
        return pin.getFrameJacobian(self.model, self.data, frame_id, LWA)

    def frame_jacobian_drift(self, frame_id):
        """J̇ q̇ (6) of a frame, LOCAL_WORLD_ALIGNED (linear rows: the classical acceleration of
        the frame origin at q̈ = 0)."""
        self._check()
        djac = pin.getFrameJacobianTimeVariation(self.model, self.data, frame_id, LWA)
        return djac @ self.v

    def frame_placement(self, frame_id):
        """oMf of a frame (pin.SE3)."""
        self._check()
        return self.data.oMf[frame_id]

    def contact_jacobian(self, contact_indices):
        """Stacked 3-row LWA Jacobians (3 nc x nv) and drifts J̇c q̇ (3 nc) of point contacts.

        contact_indices: indices into contact_frames.
        """
        self._check()
        jac = np.zeros((3 * len(contact_indices), self.nv))
        drift = np.zeros(3 * len(contact_indices))
        for row, index in enumerate(contact_indices):
            frame_id = self.contact_frame_ids[index]
            jac[3 * row:3 * row + 3] = self.frame_jacobian(frame_id)[:3]
            drift[3 * row:3 * row + 3] = self.frame_jacobian_drift(frame_id)[:3]
        return jac, drift

    def free_flight_torques(self, q, v, joint_acceleration):
        """Joint torques (NUM_JOINTS,) that give these joint accelerations at (q, v) with no
        contact, on a data of its own (the per-tick terms stay as they are): the floating base
        is unactuated, M_bb a_b + M_bj a_j + h_b = 0 sets its acceleration, and
        tau = M_jb a_b + M_jj a_j + h_j. (crba + nle: 11 us, against 91 us for update.)"""
        model, data = self.model, self._flight_data
        mass = pin.crba(model, data, np.asarray(q, dtype=float))
        if self._symmetrize:
            mass = np.triu(mass) + np.triu(mass, 1).T
        bias = pin.nonLinearEffects(model, data, np.asarray(q, dtype=float),
                                    np.asarray(v, dtype=float))
        base, joints = slice(0, NUM_BASE_DOF), slice(NUM_BASE_DOF, self.nv)
        accel_joints = np.asarray(joint_acceleration, dtype=float)
        accel_base = -np.linalg.solve(mass[base, base],
                                      mass[base, joints] @ accel_joints + bias[base])
        return mass[joints, base] @ accel_base + mass[joints, joints] @ accel_joints + bias[joints]

    def free_flight_momentum(self, q, v):
        """CoM (3,), its velocity (3,) and the centroidal angular momentum (3,), world, at
        (q, v), on the flight's data (the per-tick terms stay as they are)."""
        model, data = self.model, self._flight_data
        q, v = np.asarray(q, dtype=float), np.asarray(v, dtype=float)
        momentum = pin.computeCentroidalMomentum(model, data, q, v)
        return data.com[0].copy(), data.vcom[0].copy(), np.array(momentum.angular)

    def placement_at(self, q, joint_ids):
        """CoM (3,), contact positions (n_contacts, 3) and the given Pinocchio joints' world
        positions (len, 3) at configuration q, on a data of its own: the per-tick terms stay
        as they are.
        """
        q = np.asarray(q, dtype=float)
        if q.shape != (self.model.nq,) or not np.isfinite(q).all():
            raise ValueError(f'q must be {self.model.nq} finite values')
        model, data = self.model, self._placement_data
        pin.framesForwardKinematics(model, data, q)
        com = pin.centerOfMass(model, data, q, False).copy()
        contacts = np.array([data.oMf[fid].translation for fid in self.contact_frame_ids])
        joints = np.array([data.oMi[joint_id].translation for joint_id in joint_ids])
        return com, contacts, joints

    def contact_positions(self):
        """(n_contacts, 3) world positions of every contact frame."""
        self._check()
        return np.array([self.data.oMf[fid].translation for fid in self.contact_frame_ids])
