"""WBIC maths: filtered inverses, Pinocchio drift terms, task priority, the force QP and the
torques checked through Pinocchio's forward dynamics (ABA with the contact forces)."""
import numpy as np
import pinocchio as pin
import pytest

from humanoid_description.model import load_pinocchio_model
from humanoid_description.poses import base_height_on_surface, pose_joint_positions
from humanoid_wbic.force_qp import ReactionForceQp, cone_bounds, cone_matrix
from humanoid_wbic.linalg import (dynamically_consistent_inverse, filtered_inverse,
                                  pseudo_inverse)
from humanoid_wbic.robot_dynamics import RobotDynamics, state_from_world_twist
from humanoid_wbic.task_body_orientation import BodyOrientationTask
from humanoid_wbic.task_centroidal import CentroidalMomentumTask
from humanoid_wbic.task_com import ComPositionTask
from humanoid_wbic.task_foot import FramePositionTask
from humanoid_wbic.task_posture import JointPostureTask
from humanoid_wbic.wbic import TorqueLimits, WbicSettings, WbicSolver

ARMATURE = np.full(16, 0.04)
ALL_CONTACTS = (0, 1, 2, 3)


@pytest.fixture(scope='module')
def model():
    return load_pinocchio_model(armature=ARMATURE)


def stand_state(model, seed=0, speed=0.2):
    rng = np.random.default_rng(seed)
    qj = pose_joint_positions('stand') + rng.normal(scale=0.05, size=16)
    q = pin.neutral(model)
    q[7:] = qj
    q[2] = base_height_on_surface(model, qj)
    quat = pin.Quaternion(pin.rpy.rpyToMatrix(*rng.normal(scale=0.05, size=3)))
    q[3:7] = quat.coeffs()
    v = rng.normal(scale=speed, size=model.nv)
    return q, v


def stance_consistent(model, q, v):
    """v projected onto the null space of the four contact Jacobians (feet at rest)."""
    dyn = RobotDynamics(model)
    dyn.update(q, v)
    jac_c, _ = dyn.contact_jacobian(ALL_CONTACTS)
    return v - np.linalg.pinv(jac_c, rcond=1e-10) @ (jac_c @ v)


def make_tasks(dyn, rng):
    ori = BodyOrientationTask(dyn, kp=100.0, kd=20.0)
    ori.set_reference(pin.rpy.rpyToMatrix(*rng.normal(scale=0.1, size=3)),
                      rng.normal(scale=0.2, size=3))
    cm = CentroidalMomentumTask(kd=10.0)
    cm.set_reference(rng.normal(scale=0.5, size=3))
    com = ComPositionTask(kp=80.0, kd=15.0)
    com.set_reference(dyn.com + rng.normal(scale=0.02, size=3), rng.normal(scale=0.1, size=3))
    posture = JointPostureTask(dyn.nv, kp=50.0, kd=5.0)
    posture.set_reference(pose_joint_positions('stand') + rng.normal(scale=0.1, size=16))
    return [ori, cm, com, posture]


def test_filtered_inverse_exact_and_bounded():
    rng = np.random.default_rng(1)
    jac = rng.normal(size=(3, 8))
    assert np.allclose(pseudo_inverse(jac, 1e-6), np.linalg.pinv(jac), atol=1e-10)
    minv = np.diag(rng.uniform(0.5, 2.0, 8))
    jbar = dynamically_consistent_inverse(jac, minv, 1e-6)
    assert np.allclose(jac @ jbar, np.eye(3), atol=1e-10)
    singular = np.vstack([jac, jac[0]])          # rank 3 in 4 rows
    gram_inv = filtered_inverse(singular @ singular.T, 1e-6)
    assert np.all(np.isfinite(gram_inv)) and np.abs(gram_inv).max() < 1e4
    proj = pseudo_inverse(singular, 1e-6) @ singular
    assert np.allclose(proj @ proj, proj, atol=1e-8)   # still a projector on the range


def test_state_conversion_world_twist(model):
    rot = pin.rpy.rpyToMatrix(0.2, -0.3, 1.0)
    quat = pin.Quaternion(rot).coeffs()
    lin, ang = np.array([0.3, -0.2, 0.1]), np.array([0.5, 0.1, -0.4])
    q, v = state_from_world_twist([0, 0, 0.6], quat, lin, ang, np.zeros(16), np.zeros(16))
    data = model.createData()
    pin.forwardKinematics(model, data, q, v)
    twist = pin.getVelocity(model, data, 1, pin.LOCAL_WORLD_ALIGNED)
    assert np.allclose(twist.linear, lin) and np.allclose(twist.angular, ang)
    with pytest.raises(ValueError):
        state_from_world_twist([0, 0, np.nan], quat, lin, ang, np.zeros(16), np.zeros(16))


def test_drift_terms_match_finite_differences(model):
    """J̇q̇ of the contacts (LWA) and Ȧ_G q̇ against d/dt (J(q(t)) q̇) at fixed q̇."""
    q, v = stand_state(model, seed=2, speed=1.0)
    dyn = RobotDynamics(model)
    dyn.update(q, v)
    jac, drift = dyn.contact_jacobian(ALL_CONTACTS)
    ag_drift = dyn.centroidal_drift.copy()
    h = 1e-6
    dyn_p, dyn_m = RobotDynamics(model), RobotDynamics(model)
    dyn_p.update(pin.integrate(model, q, v * h), v)
    dyn_m.update(pin.integrate(model, q, -v * h), v)
    fd = (dyn_p.contact_jacobian(ALL_CONTACTS)[0] - dyn_m.contact_jacobian(ALL_CONTACTS)[0]) @ v
    assert np.allclose(drift, fd / (2 * h), atol=1e-5)
    fd_ag = (dyn_p.centroidal_map - dyn_m.centroidal_map) @ v / (2 * h)
    assert np.allclose(ag_drift, fd_ag, atol=1e-5)


def _conditioned(tasks, dyn, eps):
    """Per task: whether every singular value² of J_{i|pre} (kinematic) is above 10 eps, i.e.
    the filtered inverse is exact there (see linalg.py)."""
    from humanoid_wbic.linalg import pseudo_inverse
    jac_c, _ = dyn.contact_jacobian(ALL_CONTACTS)
    null = np.eye(dyn.nv) - pseudo_inverse(jac_c, eps) @ jac_c
    flags = []
    for task in tasks:
        task.update(dyn)
        jac_pre = task.jacobian @ null
        flags.append(np.linalg.svd(jac_pre, compute_uv=False).min() ** 2 > 10 * eps)
        null = null @ (np.eye(dyn.nv) - pseudo_inverse(jac_pre, eps) @ jac_pre)
    return flags


# Stand order (body, CoM, posture) and the paper's take-off / landing order (body, centroidal
# momentum, CoM, posture). In the paper's order the CoM task is nearly singular in x, y in
# double support (moving the CoM sideways with the body orientation held makes centroidal
# angular momentum that only the light arms could cancel: σ ~ 1e-3), so its directions are
# filtered and the exactness check applies only to the well-conditioned tasks above it.
ORDERS = {'stand': (0, 2, 3), 'paper': (0, 1, 2, 3)}


@pytest.mark.parametrize('order', sorted(ORDERS))
@pytest.mark.parametrize('seed', [0, 1, 2])
def test_lower_priority_tasks_do_not_disturb_higher(model, seed, order):
    q, v = stand_state(model, seed=seed)
    v = stance_consistent(model, q, v)   # feet at rest: J̇_c q̇ is then consistent
    dyn = RobotDynamics(model)
    dyn.update(q, v)
    rng = np.random.default_rng(10 + seed)
    all_tasks = make_tasks(dyn, rng)
    tasks = [all_tasks[i] for i in ORDERS[order]]
    settings = WbicSettings()
    solver = WbicSolver(settings)
    result = solver.solve(dyn, ALL_CONTACTS, tasks, np.tile([0, 0, 51.5], (4, 1)), 1.0, 1e3)
    jac_c, drift_c = dyn.contact_jacobian(ALL_CONTACTS)
    # Contacts (priority 0): no displacement, velocity or acceleration of a stance point.
    final = result.history[-1]
    assert np.abs(jac_c @ final[0]).max() < 1e-7
    assert np.abs(jac_c @ final[1]).max() < 1e-7
    assert np.abs(jac_c @ final[2] + drift_c).max() < 1e-6
    # Task i: the lower tasks' part (history[-1] - history[i]) is invisible to J_i.
    exact = _conditioned(tasks, dyn, settings.pinv_eps_kinematic)
    assert exact[0] and (order == 'paper' or all(exact[:-1]))
    checked = 0
    for i, task in enumerate(tasks[:-1], start=1):
        if not exact[i - 1]:
            break                    # below a filtered task nothing is exact any more
        checked += 1
        for k in range(3):
            lower_part = final[k] - result.history[i][k]
            scale = 1.0 + np.abs(lower_part).max()
            assert np.abs(task.jacobian @ lower_part).max() < 1e-8 * scale, (task.name, k)
    assert checked >= 2
    # The first task gets exactly what it asked for (it has room in the contact null space).
    ori = tasks[0]
    assert np.allclose(ori.jacobian @ final[0], ori.position_error, atol=1e-8)
    assert np.allclose(ori.jacobian @ final[1], ori.velocity_desired, atol=1e-8)
    assert np.allclose(ori.jacobian @ final[2] + ori.drift, ori.acceleration_command, atol=1e-6)


def test_swing_foot_task_in_single_support(model):
    q, v = stand_state(model, seed=5)
    dyn = RobotDynamics(model)
    dyn.update(q, v)
    foot = FramePositionTask(dyn, 'right_toe', kp=100.0, kd=10.0)
    target = dyn.frame_placement(foot.frame_id).translation + [0.0, 0.0, 0.03]
    foot.set_reference(target)
    ori = BodyOrientationTask(dyn, kp=100.0, kd=20.0)
    posture = JointPostureTask(dyn.nv, kp=50.0, kd=5.0)
    posture.set_reference(pose_joint_positions('stand'))
    result = WbicSolver().solve(dyn, (0, 1), [ori, foot, posture],
                                np.tile([0, 0, 103.0], (2, 1)), 1.0, 1e3)
    assert np.allclose(foot.jacobian @ result.delta_q, foot.position_error, atol=1e-6)


def _cone_ok(forces, mu, tol=1e-6):
    f = np.asarray(forces).reshape(-1, 3)
    return (np.all(f[:, 2] >= -tol) and np.all(np.abs(f[:, 0]) <= mu * f[:, 2] + tol)
            and np.all(np.abs(f[:, 1]) <= mu * f[:, 2] + tol))


@pytest.mark.parametrize('bad_reference', [False, True])
def test_qp_satisfies_floating_base_dynamics_and_cone(model, bad_reference):
    q, v = stand_state(model, seed=3)
    dyn = RobotDynamics(model)
    dyn.update(q, v)
    tasks = make_tasks(dyn, np.random.default_rng(3))
    f_ref = np.tile([0.0, 0.0, 51.5], (4, 1))
    if bad_reference:           # outside the cone: the QP must project it back in
        f_ref[0] = [80.0, 0.0, 20.0]
        f_ref[3] = [0.0, -60.0, 10.0]
    solver = WbicSolver(WbicSettings(mu=0.6))
    result = solver.solve(dyn, ALL_CONTACTS, tasks, f_ref, 1.0, 10.0)
    jac_c, _ = dyn.contact_jacobian(ALL_CONTACTS)
    lhs = (dyn.mass_matrix @ result.qddot + dyn.nle)[:6]
    rhs = (jac_c.T @ result.reaction_force.ravel())[:6]
    assert np.allclose(lhs, rhs, atol=1e-8)
    assert _cone_ok(result.reaction_force, 0.6)
    assert np.allclose(result.qddot[6:], result.qddot_cmd[6:])
    assert result.used_osqp == bad_reference


def test_qp_matches_a_reference_solver():
    """The eliminated QP against the full QP (δ_f, δ_fb and the equality) solved by Clarabel."""
    qpsolvers = pytest.importorskip('qpsolvers')
    rng = np.random.default_rng(4)
    mass_fb = np.diag([21.0, 21.0, 21.0, 1.2, 1.0, 0.4]) + 0.01
    jc_fb_t = rng.normal(size=(6, 12))
    residual = rng.normal(scale=30.0, size=6)
    f_ref = np.tile([40.0, 30.0, 20.0], 4)   # |f_x| > mu f_z: infeasible reference
    q1, q2 = np.full(12, 1.0), np.full(6, 5.0)
    qp = ReactionForceQp(0.6, 0.0, 400.0)
    f_r, delta_f, delta_fb, delta_j = qp.solve(mass_fb, jc_fb_t, residual, f_ref, q1, q2)
    # Full problem in x = [δ_f, δ_fb]: A_fb δ_fb − S_fb J_cᵀ δ_f = −r, cone on f_ref + δ_f.
    p_mat = 2 * np.diag(np.concatenate([q1, q2]))
    a_eq = np.hstack([-jc_fb_t, mass_fb])
    cone = cone_matrix(4, 0.6)
    g_in = np.hstack([cone, np.zeros((24, 6))])
    h_in = cone_bounds(4, 0.0, 400.0) - cone @ f_ref
    x = qpsolvers.solve_qp(p_mat, np.zeros(18), g_in, h_in, a_eq, -residual, solver='clarabel')
    assert np.allclose(delta_f, x[:12], atol=1e-4)
    assert np.allclose(delta_fb, x[12:], atol=1e-4)
    assert _cone_ok(f_r, 0.6)
    assert delta_j.size == 0


def test_relaxed_qp_matches_a_reference_solver():
    """Torque rows no force can meet: the QP in (δ_f, δ_j) against the full problem in
    (δ_f, δ_fb, δ_j) with the floating-base equality, solved by Clarabel; the rows hold."""
    qpsolvers = pytest.importorskip('qpsolvers')
    rng = np.random.default_rng(8)
    nj = 4
    root = rng.normal(size=(6 + nj, 6 + nj))
    root[-1] *= 0.01                            # the last joint an arm: weakly coupled
    mass = root @ root.T + np.diag([21.0, 21.0, 21.0, 1.2, 1.0, 0.4, 0.3, 0.1, 0.05, 0.02])
    mass_fb, mass_jb, mass_jj = mass[:6, :6], mass[6:, :6], mass[6:, 6:]
    jc_fb_t = rng.normal(size=(6, 12))
    jc_j_t = rng.normal(scale=0.2, size=(nj, 12))
    jc_j_t[-1] = 0.0                            # ... and no contact on its chain
    residual = rng.normal(scale=30.0, size=6)
    f_ref = np.tile([0.0, 0.0, 50.0], 4)
    q1, q2, weight = np.full(12, 1.0), np.full(6, 5.0), 100.0
    tau_nominal = rng.normal(scale=5.0, size=nj)
    tau_lower, tau_upper = np.full(nj, -1e3), np.full(nj, 1e3)
    tau_upper[3] = tau_nominal[3] - 40.0       # the last joint: 40 N m under what it asks
    torque = (mass_jb, jc_j_t, tau_nominal, tau_lower, tau_upper)
    qp = ReactionForceQp(0.6, 0.0, 400.0)
    f_r, delta_f, delta_fb, delta_j = qp.solve(mass_fb, jc_fb_t, residual, f_ref, q1, q2,
                                               torque, (mass_jj, weight))
    assert qp.last_relaxed and not qp.last_torque_bounds_met
    # x = [δ_f, δ_fb, δ_j]; Q2 on the forces' part of δ_fb, δ_fb + K δ_j.
    k_mat = np.linalg.solve(mass_fb, mass_jb.T)
    forces_part = np.hstack([np.zeros((6, 12)), np.eye(6), k_mat])
    scale = np.diag(mass_jj)
    p_mat = 2 * (np.diag(np.concatenate([q1, np.zeros(6), weight * scale ** 2]))
                 + forces_part.T @ np.diag(q2) @ forces_part)
    a_eq = np.hstack([-jc_fb_t, mass_fb, mass_jb.T])
    tau_map = np.hstack([-jc_j_t, mass_jb, mass_jj])
    cone = cone_matrix(4, 0.6)
    g_in = np.vstack([np.hstack([cone, np.zeros((24, 6 + nj))]), tau_map, -tau_map])
    h_in = np.concatenate([cone_bounds(4, 0.0, 400.0) - cone @ f_ref,
                           tau_upper - tau_nominal, tau_nominal - tau_lower])
    x = qpsolvers.solve_qp(p_mat + 1e-9 * np.eye(18 + nj), np.zeros(18 + nj), g_in, h_in,
                           a_eq, -residual, solver='clarabel')
    assert np.allclose(delta_f, x[:12], atol=1e-3)
    assert np.allclose(delta_fb, x[12:18], atol=1e-3)
    assert np.allclose(delta_j, x[18:], atol=1e-3)
    tau = tau_nominal + tau_map @ np.concatenate([delta_f, delta_fb, delta_j])
    assert tau[3] <= tau_upper[3] + 1e-3
    assert np.allclose(mass_fb @ delta_fb + mass_jb.T @ delta_j - jc_fb_t @ delta_f,
                       -residual, atol=1e-6)
    assert _cone_ok(f_r, 0.6)


def test_torque_rows_hold_the_joint_torques_inside_their_limits(model):
    """A joint bound the cone-only solve breaks: the torque rows move the forces to meet it
    (τ_ff + PD inside), the floating-base dynamics still hold; bounds no force can meet are
    met by giving up joint acceleration, or, without a relaxation weight, dropped."""
    q, v = stand_state(model, seed=5)
    dyn = RobotDynamics(model)
    dyn.update(q, v)
    f_ref = np.tile([0.0, 0.0, 51.5], (4, 1))
    kp, kd = np.full(16, 20.0), np.full(16, 0.5)
    free = WbicSolver().solve(dyn, ALL_CONTACTS, make_tasks(dyn, np.random.default_rng(5)),
                              f_ref, 1.0, 10.0)
    knee = 3     # left knee: its torque follows the left foot's forces
    feedback = kp * free.delta_q[6:] + kd * (free.qdot_cmd[6:] - v[6:])
    wide = np.full(16, 500.0)
    upper = wide.copy()
    upper[knee] = free.tau_ff[knee] + feedback[knee] - 5.0    # 5 N m under what it asked
    limits = TorqueLimits(-wide, upper, kp, kd)
    result = WbicSolver().solve(dyn, ALL_CONTACTS, make_tasks(dyn, np.random.default_rng(5)),
                                f_ref, 1.0, 10.0, limits)
    assert result.torque_limited and result.torque_bounds_met and result.used_osqp
    total = result.tau_ff + limits.feedback(result.delta_q[6:], result.qdot_cmd[6:] - v[6:])
    assert total[knee] <= upper[knee] + 1e-3
    assert np.all(total >= -wide - 1e-3) and np.all(total <= upper + 1e-3)
    jac_c, _ = dyn.contact_jacobian(ALL_CONTACTS)
    lhs = (dyn.mass_matrix @ result.qddot + dyn.nle)[:6]
    assert np.allclose(lhs, (jac_c.T @ result.reaction_force.ravel())[:6], atol=1e-6)
    assert _cone_ok(result.reaction_force, 0.6)
    # An arm joint's torque is mostly its own arm's acceleration (the forces reach it only
    # through the base's): no force meets a bound 30 N m under it. With a relaxation weight
    # the joint accelerations give way, the shoulder's far the most, and every row holds
    # (the floating-base dynamics too); without one the rows are dropped.
    shoulder = 5
    upper[shoulder] = total[shoulder] - 30.0
    relaxed = TorqueLimits(-wide, upper, kp, kd, relaxation_weight=1000.0)
    result = WbicSolver().solve(dyn, ALL_CONTACTS, make_tasks(dyn, np.random.default_rng(5)),
                                f_ref, 1.0, 10.0, relaxed)
    assert result.torque_limited and not result.torque_bounds_met and result.relaxed
    total = result.tau_ff + relaxed.feedback(result.delta_q[6:], result.qdot_cmd[6:] - v[6:])
    assert np.all(total <= upper + 1e-3) and np.all(total >= -wide - 1e-3)
    lhs = (dyn.mass_matrix @ result.qddot + dyn.nle)[:6]
    assert np.allclose(lhs, (jac_c.T @ result.reaction_force.ravel())[:6], atol=1e-6)
    given_up = result.qddot[6:] - result.qddot_cmd[6:]
    others = np.delete(np.abs(given_up), shoulder)
    assert abs(given_up[shoulder]) > 10.0 * others.max()
    assert _cone_ok(result.reaction_force, 0.6)
    dropped = TorqueLimits(-wide, upper, kp, kd)
    result = WbicSolver().solve(dyn, ALL_CONTACTS, make_tasks(dyn, np.random.default_rng(5)),
                                f_ref, 1.0, 10.0, dropped)
    assert result.torque_limited and not result.torque_bounds_met and not result.relaxed
    assert np.allclose(result.reaction_force, free.reaction_force, atol=1e-4)


def test_torques_reproduce_accelerations_through_forward_dynamics(model):
    """ABA with τ = [0; τ_ff] and the QP's contact forces as external forces gives q̈."""
    q, v = stand_state(model, seed=6)
    dyn = RobotDynamics(model)
    dyn.update(q, v)
    tasks = make_tasks(dyn, np.random.default_rng(6))
    result = WbicSolver().solve(dyn, ALL_CONTACTS, tasks, np.tile([0, 0, 51.5], (4, 1)),
                                1.0, 10.0)
    data = model.createData()
    pin.forwardKinematics(model, data, q, v)
    pin.updateFramePlacements(model, data)
    fext = [pin.Force.Zero() for _ in range(model.njoints)]
    for index, force in zip(result.contact_indices, result.reaction_force):
        frame = model.frames[dyn.contact_frame_ids[index]]
        point = data.oMf[dyn.contact_frame_ids[index]].translation
        world_force = pin.Force(force, np.cross(point, force))     # at the world origin
        fext[frame.parentJoint] += data.oMi[frame.parentJoint].actInv(world_force)
    tau = np.concatenate([np.zeros(6), result.tau_ff])
    qdd = pin.aba(model, data, q, v, tau, fext)
    assert np.allclose(qdd, result.qddot, atol=1e-6)


def test_flight_no_contact_balances_floating_base(model):
    q, v = stand_state(model, seed=7)
    q[2] += 0.3
    dyn = RobotDynamics(model)
    dyn.update(q, v)
    posture = JointPostureTask(dyn.nv, kp=50.0, kd=5.0)
    posture.set_reference(pose_joint_positions('crouch'))
    result = WbicSolver().solve(dyn, (), [posture])
    assert result.reaction_force.shape == (0, 3)
    lhs = (dyn.mass_matrix @ result.qddot + dyn.nle)[:6]
    assert np.allclose(lhs, 0.0, atol=1e-8)


def test_bad_inputs_raise_value_error(model):
    dyn = RobotDynamics(model)
    q, v = stand_state(model)
    v[3] = np.nan
    with pytest.raises(ValueError):
        dyn.update(q, v)
    with pytest.raises(ValueError):
        WbicSettings(mu=-1.0)
    with pytest.raises(ValueError):
        ComPositionTask(kp=-1.0)
