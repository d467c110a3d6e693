"""Whole-body impulse control (Kim et al. 2019; docs/control_equations.md), robot-agnostic.

Given a ``RobotDynamics`` updated at the present (q, v), the active point contacts, the tasks in
priority order and the reference reaction forces:

1. Contact constraint: J_c (3 n_c x nv) and J̇_c q̇. Kinematic projector N₀ = I − J_c⁺ J_c for the
   Δq and q̇ recursions (as Cheetah-Software's KinWBC), dynamically consistent projector
   N₀ = I − J̄_c J_c and q̈₀ = J̄_c (−J̇_c q̇) for the q̈ recursion, J̄ = A⁻¹Jᵀ(JA⁻¹Jᵀ)⁻¹.
2. Tasks i = 1..n, J_{i|pre} = J_i N_{i−1}:
       Δq_i = Δq_{i−1} + J_{i|pre}⁺ (e_i − J_i Δq_{i−1})
       q̇_i  = q̇_{i−1}  + J_{i|pre}⁺ (ẋ_i^des − J_i q̇_{i−1})
       q̈_i  = q̈_{i−1}  + J̄_{i|pre} (ẍ_i^cmd − J̇_i q̇ − J_i q̈_{i−1})
       N_i = N_{i−1} (I − J_{i|pre}⁺ J_{i|pre})   (kinematic; dynamic with J̄ likewise)
3. The reaction-force QP (force_qp.py) relaxes the floating-base acceleration and the forces
   (and the joint accelerations where the actuators' torque limits need it).
4. τ_ff = S_j (A q̈ + b + g − J_cᵀ f_r), q_des = q_j + Δq_j, q̇_des = q̇_j^cmd.

All inverses are the filtered inverses of linalg.py (exact above eps, damped below).
"""
from dataclasses import dataclass, field

import numpy as np

from humanoid_wbic.force_qp import ReactionForceQp
from humanoid_wbic.linalg import damped_solve, dynamically_consistent_inverse, pseudo_inverse

NUM_BASE_DOF = 6


@dataclass
class WbicSettings:
    """Numerical settings of the solver (see config/wbic.yaml for the values and why).

    pinv_eps_kinematic: eps of the filtered inverse of J Jᵀ.
    pinv_eps_dynamic: eps of the filtered inverse of J A⁻¹ Jᵀ.
    mu, fz_min, fz_max: the friction pyramid and normal-force bounds per contact point (N).
    """

    pinv_eps_kinematic: float = 1e-4
    pinv_eps_dynamic: float = 1e-4
    mu: float = 0.6
    fz_min: float = 0.0
    fz_max: float = 400.0

    def __post_init__(self):
        for name in ('pinv_eps_kinematic', 'pinv_eps_dynamic', 'mu', 'fz_max'):
            value = getattr(self, name)
            if not (np.isfinite(value) and value > 0.0):
                raise ValueError(f'{name} must be finite and > 0, not {value}')
        if not 0.0 <= self.fz_min < self.fz_max:
            raise ValueError(f'need 0 <= fz_min < fz_max, got {self.fz_min}, {self.fz_max}')


@dataclass
class TorqueLimits:
    """The joint torque interval (N m, project joint order) the command must stay in, and
    the joint PD the command adds on top of τ_ff: kp clip(Δq, ±max_delta_q) + kd q̇ error."""

    lower: np.ndarray
    upper: np.ndarray
    kp: np.ndarray
    kd: np.ndarray
    max_delta_q: float = np.inf
    # Where no force meets the limits, the joint accelerations give way at this weight per
    # (N m)² of the torque they stand for (force_qp.py); None: the limits are dropped instead.
    relaxation_weight: float | None = None

    def feedback(self, delta_q, velocity_error):
        return (self.kp * np.clip(delta_q, -self.max_delta_q, self.max_delta_q)
                + self.kd * velocity_error)


@dataclass
class WbicResult:
    """One WBIC solve. Joint arrays in project order; forces (n_c, 3) world frame."""

    tau_ff: np.ndarray
    q_des: np.ndarray
    qd_des: np.ndarray
    delta_q: np.ndarray              # nv
    qdot_cmd: np.ndarray             # nv
    qddot_cmd: np.ndarray            # nv, before the QP
    qddot: np.ndarray                # nv, q̈^cmd + [δ_fb; 0]
    contact_indices: tuple
    reaction_force: np.ndarray       # (n_c, 3)
    delta_f: np.ndarray
    delta_fb: np.ndarray
    used_osqp: bool = False
    torque_limited: bool = False     # the QP had joint torque rows
    torque_bounds_met: bool = True   # ... and met them with the tasks' joint accelerations
    relaxed: bool = False            # ... or by relaxing those (False too: rows dropped)
    task_names: tuple = field(default_factory=tuple)
    # (Δq_i, q̇_i, q̈_i) after the contact constraint (i = 0) and after each task i = 1..n:
    # what the priority tests look at.
    history: list = field(default_factory=list)


class WbicSolver:
    """The generic WBIC; see the module docstring. One instance per controller (owns the QP)."""

    def __init__(self, settings=None):
        self.settings = settings or WbicSettings()
        self.qp = ReactionForceQp(self.settings.mu, self.settings.fz_min, self.settings.fz_max)
        self._identities = {}          # nv -> read-only np.eye(nv) (built once, not per solve)

    def _identity(self, nv):
        eye = self._identities.get(nv)
        if eye is None:
            eye = np.eye(nv)
            eye.flags.writeable = False
            self._identities[nv] = eye
        return eye

    def _last_task(self, task, null_kin, null_dyn, minv, delta_q, qdot, qdd):
        """The lowest-priority task: the same recursion, but its own projector is never needed,
        so only vectors are formed, with plain damped least squares (λ² = eps) instead of the
        eigenvalue filter. Its contribution J_preᵀ(·) lies in the range of N_{n−1} either way,
        so the tasks above it stay undisturbed exactly as with the filtered inverse."""
        jac = task.jacobian
        jac_pre = jac @ null_kin
        rhs = np.column_stack([task.position_error - jac @ delta_q,
                               task.velocity_desired - jac @ qdot])
        sol = jac_pre.T @ damped_solve(jac_pre @ jac_pre.T, rhs,
                                       self.settings.pinv_eps_kinematic)
        jac_pre_dyn = jac @ null_dyn
        jm = jac_pre_dyn @ minv
        acc = task.acceleration_command - task.drift - jac @ qdd
        qdd = qdd + jm.T @ damped_solve(jm @ jac_pre_dyn.T, acc, self.settings.pinv_eps_dynamic)
        return delta_q + sol[:, 0], qdot + sol[:, 1], qdd

    def solve(self, dyn, contact_indices, tasks, f_ref=None, q1=1.0, q2=1.0,
              torque_limits=None):
        """Run the WBIC at the state held by dyn.

        contact_indices: indices (into dyn.contact_frames) of the contacts in stance.
        tasks: Task objects in priority order; each is updated here (set references first).
        f_ref: (n_c, 3) reference reaction forces (world, N); None = zero.
        q1: diagonal weight(s) on δ_f (scalar or 3 n_c); q2: on δ_fb (scalar or 6).
        torque_limits: optional TorqueLimits: the interval the joint torque (τ_ff plus the
        joint PD the command adds) must stay in; the QP's torque rows (force_qp.py).
        Raises force_qp.QpError when the QP fails; ValueError on bad inputs.
        """
        eps_k, eps_d = self.settings.pinv_eps_kinematic, self.settings.pinv_eps_dynamic
        contact_indices = tuple(int(i) for i in contact_indices)
        nc = len(contact_indices)
        nv = dyn.nv
        eye = self._identity(nv)
        minv = dyn.mass_matrix_inv
        f_ref = np.zeros((nc, 3)) if f_ref is None else np.asarray(f_ref, dtype=float)
        if f_ref.shape != (nc, 3) or not np.isfinite(f_ref).all():
            raise ValueError(f'f_ref must be a finite ({nc}, 3) array')
        q1 = np.broadcast_to(np.asarray(q1, dtype=float), (3 * nc,))
        q2 = np.broadcast_to(np.asarray(q2, dtype=float), (NUM_BASE_DOF,))
        if (q1 <= 0.0).any() or (q2 <= 0.0).any():
            raise ValueError('QP weights q1, q2 must be > 0')

        # 1. Contact constraint.
        if nc:
            jac_c, drift_c = dyn.contact_jacobian(contact_indices)
            null_kin = eye - pseudo_inverse(jac_c, eps_k) @ jac_c
            jbar_c = dynamically_consistent_inverse(jac_c, minv, eps_d)
            qdd = jbar_c @ (-drift_c)
            null_dyn = eye - jbar_c @ jac_c
        else:
            jac_c, drift_c = np.zeros((0, nv)), np.zeros(0)
            null_kin, null_dyn, qdd = eye, eye, np.zeros(nv)

        # 2. Prioritised tasks.
        delta_q = np.zeros(nv)
        qdot = np.zeros(nv)
        history = [(delta_q, qdot, qdd)]
        last = len(tasks) - 1
        for index, task in enumerate(tasks):
            task.update(dyn)
            jac = task.jacobian
            if index == last:
                delta_q, qdot, qdd = self._last_task(task, null_kin, null_dyn, minv,
                                                     delta_q, qdot, qdd)
                history.append((delta_q, qdot, qdd))
                break
            jac_pre = jac @ null_kin
            jpinv = pseudo_inverse(jac_pre, eps_k)
            delta_q = delta_q + jpinv @ (task.position_error - jac @ delta_q)
            qdot = qdot + jpinv @ (task.velocity_desired - jac @ qdot)
            jac_pre_dyn = jac @ null_dyn
            jbar = dynamically_consistent_inverse(jac_pre_dyn, minv, eps_d)
            qdd = qdd + jbar @ (task.acceleration_command - task.drift - jac @ qdd)
            null_kin = null_kin @ (eye - jpinv @ jac_pre)
            null_dyn = null_dyn @ (eye - jbar @ jac_pre_dyn)
            history.append((delta_q, qdot, qdd))

        # 3. Reaction-force QP (δ_fb eliminated through the 6 floating-base equations).
        mass = dyn.mass_matrix
        jc_fb_t = jac_c[:, :NUM_BASE_DOF].T
        f_ref_flat = f_ref.ravel()
        residual = ((mass[:NUM_BASE_DOF] @ qdd) + dyn.nle[:NUM_BASE_DOF]
                    - jc_fb_t @ f_ref_flat)
        torque, relaxation = None, None
        if torque_limits is not None and nc:
            joints = slice(NUM_BASE_DOF, nv)
            # The PD part of the command is known now (Δq, q̇_cmd): the rows bound τ_ff by
            # the interval less it.
            feedback = torque_limits.feedback(delta_q[joints], qdot[joints] - dyn.v[joints])
            tau_nominal = (mass[joints] @ qdd + dyn.nle[joints]
                           - jac_c[:, joints].T @ f_ref_flat)
            torque = (mass[joints, :NUM_BASE_DOF], jac_c[:, joints].T, tau_nominal,
                      torque_limits.lower - feedback, torque_limits.upper - feedback)
            if torque_limits.relaxation_weight is not None:
                relaxation = (mass[joints, joints], torque_limits.relaxation_weight)
        f_r, delta_f, delta_fb, delta_j = self.qp.solve(
            mass[:NUM_BASE_DOF, :NUM_BASE_DOF], jc_fb_t, residual, f_ref_flat, q1, q2, torque,
            relaxation)

        # 4. Torques and joint commands.
        qdd_final = qdd.copy()
        qdd_final[:NUM_BASE_DOF] += delta_fb
        if delta_j.size:
            qdd_final[NUM_BASE_DOF:] += delta_j
        tau_full = mass @ qdd_final + dyn.nle - jac_c.T @ f_r
        return WbicResult(
            tau_ff=tau_full[NUM_BASE_DOF:], q_des=dyn.joint_positions + delta_q[NUM_BASE_DOF:],
            qd_des=qdot[NUM_BASE_DOF:].copy(), delta_q=delta_q, qdot_cmd=qdot, qddot_cmd=qdd,
            qddot=qdd_final, contact_indices=contact_indices, reaction_force=f_r.reshape(nc, 3),
            delta_f=delta_f, delta_fb=delta_fb, used_osqp=self.qp.last_used_osqp,
            torque_limited=torque is not None, torque_bounds_met=self.qp.last_torque_bounds_met,
            relaxed=self.qp.last_relaxed,
            task_names=tuple(task.name for task in tasks), history=history)
