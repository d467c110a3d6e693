"""The motion selector's reference X_ref: an interpolation from the initial to the terminal state.

Initial state: standing at rest in the 'stand' pose on the start surface. Terminal state: at
touchdown, rotated by the motion's rotation about its main axis, the CoM displaced by the
motion's displacement, landing posture on the landing surface. In between, interpolation:

* joints: leg flexion a (hip pitch -a, knee 2a, ankle -a) smoothstep stand -> crouch (mid
  stance) -> lift-off extension -> tuck (mid-flight) -> landing posture; arms stay as in stand;
* main orientation angle: smoothstep to a small share of the rotation at lift-off, then linear
  (constant rate) to the target at touchdown; the two other angles 0;
* base position: in stance it keeps the feet where they started; in flight the CoM follows the
  ballistic arc from its lift-off point to the terminal CoM (the interpolation in time that
  gravity allows), and the base is placed under that CoM;
* velocities and accelerations: backward differences of the above (the same backward Euler as
  the continuity constraints); CAM h = A_CAM(q) qd; forces m (rdd - g) shared by the four
  contacts in stance, 0 in flight.

The reference is also the initial guess of the solver.
"""

import numpy as np
from humanoid_description.joints import joint_index
from humanoid_description.poses import pose_joint_positions

from humanoid_planner import layout as lay
from humanoid_planner.kinematics import NC

STAND_FLEXION = 0.55


def smoothstep(u):
    """3u^2 - 2u^3 on [0, 1] (clipped)."""
    u = np.clip(u, 0.0, 1.0)
    return u * u * (3.0 - 2.0 * u)


def flexed_pose(flexion):
    """Stand pose with the legs at flexion a: hip pitch -a, knee 2a, ankle -a."""
    joints = pose_joint_positions('stand')
    for side in ('left', 'right'):
        joints[joint_index(f'{side}_hip_pitch')] = -flexion
        joints[joint_index(f'{side}_knee')] = 2.0 * flexion
        joints[joint_index(f'{side}_ankle')] = -flexion
    return joints


def _interp_keys(t, keys):
    """Smoothstep interpolation through (time, value) keys."""
    for (t0, v0), (t1, v1) in zip(keys[:-1], keys[1:]):
        if t <= t1:
            return v0 + (v1 - v0) * smoothstep((t - t0) / max(t1 - t0, 1e-9))
    return keys[-1][1]


def initial_configuration(funcs, start_surface):
    """q (22,) of the standing start: stand pose, upright, lowest contact on the surface."""
    q = np.zeros(lay.NX)[lay.Q]
    q[6:] = pose_joint_positions('stand')
    contacts = np.array(funcs['contacts'](q)).reshape(NC, 3)
    q[2] = start_surface - contacts[:, 2].min()
    return q


def start_configuration(task, funcs):
    """q (22,) of a task's knot 0: its measured start if it has one, else the stand pose."""
    if task.start_configuration is not None:
        return np.asarray(task.start_configuration, dtype=float)
    return initial_configuration(funcs, task.start_surface)


def build_reference(task, funcs, mass):
    """(n_knots, NX) reference X_ref of a MotionTask (forces in N).

    funcs: {'com': Function(q), 'contacts': Function(q), 'cam': Function(q, qd)} numeric.
    """
    n = task.n_knots
    dt = task.dt
    t_lo, t_td = task.liftoff_time, task.touchdown_time
    flex = task.flexion
    flex_keys = [(0.0, STAND_FLEXION), (0.55 * t_lo, flex['crouch']), (t_lo, flex['liftoff']),
                 (t_lo + 0.45 * (t_td - t_lo), flex['tuck']), (t_td, flex['landing'])]
    q0 = start_configuration(task, funcs)
    c0 = np.array(funcs['contacts'](q0)).reshape(NC, 3)
    r0 = np.array(funcs['com'](q0)).ravel()
    target = task.rotation
    lo_angle = task.liftoff_rotation_fraction * target
    qs = np.zeros((n, 22))
    for k in range(n):
        t = k * dt
        q = np.zeros(22)
        q[6:] = flexed_pose(_interp_keys(t, flex_keys))
        if t <= t_lo:
            q[3] = lo_angle * smoothstep(t / t_lo)
            rel = np.array(funcs['contacts'](q)).reshape(NC, 3)
            q[0:3] = c0.mean(axis=0) - rel.mean(axis=0)
        else:
            q[3] = lo_angle + (target - lo_angle) * (t - t_lo) / (t_td - t_lo)
        qs[k] = q
    # Flight: ballistic CoM from the lift-off CoM to the terminal CoM.
    r_lo = np.array(funcs['com'](qs[task.n_stance])).ravel()
    q_land = np.zeros(22)
    q_land[3] = target
    q_land[6:] = flexed_pose(flex['landing'])
    land_rel = np.array(funcs['contacts'](q_land)).reshape(NC, 3)
    com_rel = np.array(funcs['com'](q_land)).ravel()
    r_td = np.array([r0[0] + task.displacement[0], r0[1] + task.displacement[1],
                     task.landing_surface + com_rel[2] - land_rel[:, 2].min()])
    t_f = t_td - t_lo
    gravity = np.array([0.0, 0.0, -lay.GRAVITY])
    v_lo = (r_td - r_lo - 0.5 * gravity * t_f ** 2) / t_f
    for k in range(task.n_stance + 1, n):
        tau = k * dt - t_lo
        r = r_lo + v_lo * tau + 0.5 * gravity * tau ** 2
        q = qs[k].copy()
        q[0:3] = 0.0
        q[0:3] = r - np.array(funcs['com'](q)).ravel()
        qs[k] = q
    ref = np.zeros((n, lay.NX))
    ref[:, lay.Q] = qs
    ref[1:, lay.QD] = np.diff(qs, axis=0) / dt
    for k in range(n):
        ref[k, lay.R] = np.array(funcs['com'](qs[k])).ravel()
        ref[k, lay.C] = np.array(funcs['contacts'](qs[k])).ravel()
        ref[k, lay.H] = np.array(funcs['cam'](qs[k], ref[k, lay.QD])).ravel()
    ref[1:, lay.RD] = np.diff(ref[:, lay.R], axis=0) / dt
    ref[1:, lay.RDD] = np.diff(ref[:, lay.RD], axis=0) / dt
    ref[1:, lay.HD] = np.diff(ref[:, lay.H], axis=0) / dt
    for k in range(n):
        if k <= task.n_stance:
            ref[k, lay.C] = c0.ravel()
            total = mass * (ref[k, lay.RDD] - gravity)
            total[2] = max(total[2], 0.0)
            ref[k, lay.F] = np.tile(total / NC, NC)
        else:
            ref[k, lay.F] = 0.0
    ref[0, lay.RDD] = 0.0
    ref[0, lay.HD] = 0.0
    return ref
