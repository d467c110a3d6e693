"""The exact check of a plan: eq. (13) joint torques with Pinocchio against the actuator model.

tau = S_j (H qdd + C qd + tau_G - sum_i J_c,i^T f_i) knot by knot, with Pinocchio's rnea and the
planned contact forces. Pinocchio's free-flyer velocity is local ([R^T pd, R^T omega_world, sd]);
its acceleration is the time derivative of that vector. The backward differences (the planner's
discretisation; knot 0, at rest, has zero acceleration) are taken in the world frame (base
linear and angular acceleration, joint accelerations) and then mapped to Pinocchio's local
spatial acceleration, a_lin = R^T pdd - omega_l x v_l, a_ang = R^T omegad: differencing the
local velocities directly adds a first-order error of the rotating frame (omega dt ~ 0.35 rad
per knot in a flip), about 150 N of spurious base force. The contact
Jacobians are LOCAL_WORLD_ALIGNED (world-frame point velocity), matching world-frame forces.

Limits: ``ActuatorModel.torque_limits(qd, bus)`` (the full model: back-EMF, current,
saturation, gearbox) at each knot's bus voltage, which the battery model of eq. (4)-(5) gives
for that knot's electrical power (from the full 60 V). The ratio of a joint at a knot is
tau / tau_max for tau >= 0 and tau / tau_min for tau < 0 (1.0 = on the limit).
"""

import numpy as np


def pinocchio_state(base_position, quaternion_xyzw, rotation, joint_position, base_velocity,
                    angular_velocity, joint_velocity):
    """Pinocchio (q, v) of one knot from world-frame quantities."""
    q = np.concatenate([base_position, quaternion_xyzw, joint_position])
    v = np.concatenate([rotation.T @ base_velocity, rotation.T @ angular_velocity,
                        joint_velocity])
    return q, v


def exact_generalized_forces(model, data, plan_arrays, dt):
    """(n, 6 + 16) eq. (13) before S_j: rows 0-5 the unactuated base wrench residual.

    plan_arrays: dict with 'base_position', 'base_orientation' (xyzw), 'rotation' (n, 3, 3),
    'joint_position', 'base_linear_velocity', 'base_angular_velocity', 'joint_velocity',
    'contact_force' (n, 4, 3); contact frames in humanoid_description CONTACT_NAMES order.
    """
    import pinocchio as pin
    from humanoid_description.joints import CONTACT_NAMES
    n = len(plan_arrays['base_position'])
    frames = [model.getFrameId(name) for name in CONTACT_NAMES]
    states = [pinocchio_state(plan_arrays['base_position'][k],
                              plan_arrays['base_orientation'][k], plan_arrays['rotation'][k],
                              plan_arrays['joint_position'][k],
                              plan_arrays['base_linear_velocity'][k],
                              plan_arrays['base_angular_velocity'][k],
                              plan_arrays['joint_velocity'][k]) for k in range(n)]
    out = np.zeros((n, model.nv))
    lin_w = np.asarray(plan_arrays['base_linear_velocity'])
    ang_w = np.asarray(plan_arrays['base_angular_velocity'])
    joint_v = np.asarray(plan_arrays['joint_velocity'])
    for k, (q, v) in enumerate(states):
        a = np.zeros(model.nv)
        if k > 0:
            rot = plan_arrays['rotation'][k]
            v_l, w_l = v[:3], v[3:6]
            a[:3] = rot.T @ ((lin_w[k] - lin_w[k - 1]) / dt) - np.cross(w_l, v_l)
            a[3:6] = rot.T @ ((ang_w[k] - ang_w[k - 1]) / dt)
            a[6:] = (joint_v[k] - joint_v[k - 1]) / dt
        tau = np.array(pin.rnea(model, data, q, v, a))
        pin.computeJointJacobians(model, data, q)
        pin.updateFramePlacements(model, data)
        for i, frame in enumerate(frames):
            force = plan_arrays['contact_force'][k][i]
            if np.any(force):
                jac = pin.getFrameJacobian(model, data, frame, pin.LOCAL_WORLD_ALIGNED)[:3]
                tau -= jac.T @ force
        out[k] = tau
    return out


def torque_ratios(actuators, battery, joint_velocity, joint_torque):
    """(ratios (n, 16), bus voltages (n,)) of the exact torques against the full model."""
    joint_velocity = np.atleast_2d(joint_velocity)
    joint_torque = np.atleast_2d(joint_torque)
    n = len(joint_torque)
    ratios = np.zeros_like(joint_torque)
    buses = np.zeros(n)
    for k in range(n):
        power = battery.power_drawn(joint_velocity[k], joint_torque[k])
        buses[k] = battery.bus_voltage(power)
        tau_min, tau_max = actuators.torque_limits(joint_velocity[k], buses[k])
        tau = joint_torque[k]
        upper = np.where(tau_max > 1e-9, tau / np.maximum(tau_max, 1e-9), np.inf)
        lower = np.where(tau_min < -1e-9, tau / np.minimum(tau_min, -1e-9), np.inf)
        ratio = np.where(tau >= 0.0, upper, lower)
        ratio[np.abs(tau) < 1e-9] = 0.0
        ratios[k] = ratio
    return ratios, buses
