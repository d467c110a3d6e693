"""The figures of a run computed from its recorded topics (no ROS): applied torque against the
actuator model, joint and centroidal tracking, the momentum at lift-off and at touchdown, the
contact forces. Plain numpy arrays, for the plots, the page, tests and notebooks.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from humanoid_description import graph
from humanoid_description.centroidal import impact_capture_point, momentum_about_feet
from humanoid_description.joints import CONTACT_NAMES, NUM_CONTACTS
from humanoid_recording.evaluation import joint_matrix, quaternion_to_matrix
from humanoid_recording.report.run_data import RunData, nearest_index, stamp_order, vectors


@dataclass
class TorqueCurves:
    """Applied torque and the interval the sim clipped it to, at each /actuator_state sample.

    ``tau_min``/``tau_max``: the interval recorded with the torque (the actuator model at the
    joint speed and bus the physics step started with); ``velocity``: the /joint_states speed
    nearest in sim time (the step's end). The model's interval at that end speed is the
    evaluation's envelope check (torque_quality.py).
    """

    time: np.ndarray       # (N,) s
    applied: np.ndarray    # (N, 16) N m, /joint_states effort
    velocity: np.ndarray   # (N, 16) rad/s
    bus: np.ndarray        # (N,) V
    tau_min: np.ndarray    # (N, 16) N m
    tau_max: np.ndarray    # (N, 16) N m

    def utilisation(self) -> np.ndarray:
        """(N, 16) applied / limit on the side the torque is on (1 = at the limit)."""
        with np.errstate(divide='ignore', invalid='ignore'):
            upper = np.where(np.abs(self.tau_max) > 1e-9, self.applied / self.tau_max, 0.0)
            lower = np.where(np.abs(self.tau_min) > 1e-9, self.applied / self.tau_min, 0.0)
        return np.where(self.applied >= 0.0, upper, lower)

    def excess(self) -> np.ndarray:
        """(N, 16) N m by which the applied torque is outside the interval (0 inside)."""
        return np.maximum(0.0, np.maximum(self.applied - self.tau_max,
                                          self.tau_min - self.applied))


def torque_curves(run: RunData, actuator_model) -> TorqueCurves:
    """Applied torque against the interval of the sim's clip (needs /joint_states and
    /actuator_state). ``actuator_model`` is unused: the interval is the recorded one."""
    joints = run.series[graph.JOINT_STATES]
    actuator = run.series[graph.ACTUATOR_STATE]
    order = stamp_order(actuator)
    time = actuator.publish_time_s[order]
    # The applied torque's interval was the model's at the step's start speed: recomputed at
    # the published (end) speed, an elbow whipped towards its no-load speed read 557 % of it.
    tau_min, tau_max, applied = (np.asarray(actuator.field(name), dtype=float)[order]
                                 for name in ('tau_min', 'tau_max', 'tau_applied'))
    bus = np.asarray(actuator.field('bus_voltage'), dtype=float)[order]
    j_order = stamp_order(joints)
    velocity = joint_matrix(joints, 'velocity')[j_order][
        nearest_index(joints.publish_time_s[j_order], time)]
    return TorqueCurves(time, applied, velocity, bus, tau_min, tau_max)


@dataclass
class JointTracking:
    """WBIC joint targets against measured joint angles."""

    command_time: np.ndarray   # (M,) s
    q_des: np.ndarray          # (M, 16) rad; NaN where the joint was not position-controlled
    time: np.ndarray           # (N,) s
    q: np.ndarray              # (N, 16) rad
    sources: list[str]         # /joint_command source per command


def joint_tracking(run: RunData) -> JointTracking:
    """Commanded and measured joint angles (needs /joint_command and /joint_states).

    A target counts only where the command tracked it: mode TRACK and kp > 0.
    """
    command = run.series[graph.JOINT_COMMAND]
    order = stamp_order(command)
    q_des = joint_matrix(command, 'q_des')[order]
    kp = joint_matrix(command, 'kp')[order]
    mode = np.asarray([m.mode for m in command.messages])[order]
    q_des[(mode[:, None] != 0) | ~(kp > 0.0)] = np.nan
    joints = run.series[graph.JOINT_STATES]
    j_order = stamp_order(joints)
    return JointTracking(command.publish_time_s[order], q_des, joints.publish_time_s[j_order],
                         joint_matrix(joints, 'position')[j_order],
                         [command.messages[i].source for i in order])


@dataclass
class StateArrays:
    """The recorded /robot_state as arrays (sorted by stamp)."""

    time: np.ndarray         # (N,)
    position: np.ndarray     # (N, 3) base, world
    quat_wxyz: np.ndarray    # (N, 4)
    linear: np.ndarray       # (N, 3) base velocity, world
    angular: np.ndarray      # (N, 3) base angular velocity, world
    q: np.ndarray            # (N, 16)
    qd: np.ndarray           # (N, 16)
    foot_force: np.ndarray   # (N, 4) N
    contacts: np.ndarray     # (N, 4) bool


def state_arrays(run: RunData) -> StateArrays:
    """/robot_state as arrays in project joint order."""
    state = run.series[graph.ROBOT_STATE]
    order = stamp_order(state)
    quat = np.stack([np.asarray(state.field(f'base_pose.orientation.{a}'), dtype=float)
                     for a in 'wxyz'], -1)
    forces = np.asarray([np.resize(np.asarray(m.foot_normal_force, dtype=float), NUM_CONTACTS)
                         for m in state.messages])
    return StateArrays(
        state.publish_time_s[order], vectors(state, 'base_pose.position')[order], quat[order],
        vectors(state, 'base_twist.linear')[order], vectors(state, 'base_twist.angular')[order],
        joint_matrix(state, 'joint_position', 'joint_name')[order],
        joint_matrix(state, 'joint_velocity', 'joint_name')[order], forces[order],
        np.asarray(state.field('foot_contact'), dtype=bool)[order])


@dataclass
class CentroidalTracking:
    """Planned and actual CoM and centroidal angular momentum (world frame, about the CoM)."""

    time: np.ndarray               # (N,) s
    com: np.ndarray                # (N, 3) m
    angular_momentum: np.ndarray   # (N, 3) kg m^2/s
    plan_time: np.ndarray          # (K,) s, sim time of the knots
    plan_com: np.ndarray           # (K, 3)
    plan_angular_momentum: np.ndarray  # (K, 3)


def centroidal_momentum(states: StateArrays, pin_model=None) -> tuple[np.ndarray, np.ndarray]:
    """CoM (N, 3) and centroidal momentum (N, 6: linear, angular) of recorded states.

    Pinocchio's free flyer: q = [base xyz, quat xyzw, joints], v = [R^T v_world,
    R^T omega_world, qd]; ``pin.computeCentroidalMomentum`` is about the CoM, world-aligned.
    """
    import pinocchio as pin
    model = pinocchio_model(pin_model)
    data = model.createData()
    count = len(states.time)
    com = np.full((count, 3), np.nan)
    momentum = np.full((count, 6), np.nan)
    for i in range(count):
        configuration = _pinocchio_state(states, i)
        if configuration is None:
            continue
        momentum[i] = pin.computeCentroidalMomentum(model, data, *configuration).vector
        com[i] = data.com[0]
    return com, momentum


def pinocchio_model(pin_model=None):
    """pin_model, or the robot's (parsed from its URDF, ~0.1 s) when None."""
    from humanoid_description.model import load_pinocchio_model
    return pin_model if pin_model is not None else load_pinocchio_model()


def xyz(vector) -> np.ndarray:
    """(3,) of a geometry_msgs Vector3 / Point."""
    return np.array([vector.x, vector.y, vector.z], dtype=float)


def signed(values, digits: int) -> str:
    return ' '.join(f'{x:+.{digits}f}' for x in values)


def _pinocchio_state(states: StateArrays, i: int):
    """(q, v) of recorded state i for Pinocchio's free flyer; None if it is not finite."""
    if not (np.all(np.isfinite(states.q[i])) and np.all(np.isfinite(states.qd[i]))):
        return None
    rotation = quaternion_to_matrix(*states.quat_wxyz[i])
    quat = states.quat_wxyz[i] / np.linalg.norm(states.quat_wxyz[i])
    q = np.concatenate([states.position[i], quat[[1, 2, 3, 0]], states.q[i]])
    v = np.concatenate([rotation.T @ states.linear[i], rotation.T @ states.angular[i],
                        states.qd[i]])
    return q, v


@dataclass
class TouchdownMomentum:
    """Whole-body angular momentum about the feet at the first touchdown, world axes.

    The ground's impulse acts at the feet, so L_c = L_G + (r_G - r_c) x m v_G about the feet's
    centre r_c carries through the impact to the landing; with a touchdown speed v_z each
    centimetre of the feet's offset from the CoM moves it by m v_z / 100 (~0.45 kg m^2/s for a
    flip). Its pitch part told the outcome of 33 of 36 closed-loop back flips (two plans):
    landings that stood upright -4.2..-7.1 kg m^2/s, flips that went on over -7.2..-11.8,
    those that fell forward or knelt -0.1..-4.1 (docs/control_equations.md, Flight).

    The capture point turns it into a place: once the turn is stopped L_c is the CoM moving at
    v = (L_c,y, -L_c,x) / (m h) at the height h over the feet, and the linear inverted
    pendulum stops over xi = (r_G - r_c) + v sqrt(h / g) (horizontal, from the feet's centre).
    Inside the feet (heel to toe -0.067..+0.067 m from their centre) the landing can stop the
    CoM; outside it cannot without a step. It sorted 55 closed-loop flat back flips on five
    plans: the 18 that stood had -0.054..+0.040 m, the ones that went on over had less, the
    ones that fell forward more; eight failures fell inside that band, four of them on one plan
    that landed with its knees bent 1.3 rad. NaN where the CoM is not
    over the feet.
    """

    time: float                    # s, the pre-impact state's
    measured: np.ndarray           # (3,) kg m^2/s about the feet's centre where they came down
    planned: np.ndarray            # (3,) the plan's touchdown knot's, about its contacts
    feet_offset: np.ndarray        # (3,) m, feet's centre - CoM, measured
    planned_feet_offset: np.ndarray
    capture_point: np.ndarray      # (2,) m, x y of xi from the feet's centre, measured
    planned_capture_point: np.ndarray

    def summary(self) -> str:
        return (f'touchdown angular momentum about the feet (x y z) {signed(self.measured, 2)} '
                f'kg m^2/s, plan {signed(self.planned, 2)}; capture point (x y) '
                f'{signed(self.capture_point, 3)} m from the feet, plan '
                f'{signed(self.planned_capture_point, 3)}')


def touchdown_momentum(run: RunData, states: StateArrays, pin_model=None,
                       settle_s: float = 0.02) -> TouchdownMomentum | None:
    """TouchdownMomentum of the first touchdown: the last state before it (CoM, velocity,
    centroidal momentum) about the feet's centre settle_s after it (the feet come down heel or
    toe first and then flat); None without a touchdown, a plan or states around it."""
    if run.touchdown is None or run.plan is None or not run.plan.knots:
        return None
    before = np.flatnonzero(states.time < run.touchdown)
    after = np.flatnonzero(states.time >= run.touchdown + settle_s)
    if before.size == 0 or after.size == 0:
        return None
    import pinocchio as pin
    model = pinocchio_model(pin_model)
    data = model.createData()
    mass = pin.computeTotalMass(model)
    gravity = float(np.linalg.norm(model.gravity.linear))   # the model's own, not a literal
    planted = _pinocchio_state(states, after[0])
    moving = _pinocchio_state(states, before[-1])
    if planted is None or moving is None:
        return None
    pin.framesForwardKinematics(model, data, planted[0])
    feet = np.mean([data.oMf[model.getFrameId(name)].translation for name in CONTACT_NAMES],
                   axis=0)
    momentum = pin.computeCentroidalMomentum(model, data, *moving)
    com = data.com[0].copy()
    measured = momentum_about_feet(momentum.angular, feet - com, momentum.linear)
    knot = min(run.plan.knots, key=lambda k: abs(k.time - run.plan.touchdown_time))
    plan_com, plan_feet = xyz(knot.com_position), np.mean(
        [xyz(p) for p in knot.contact_position], axis=0)
    planned = momentum_about_feet(xyz(knot.centroidal_angular_momentum), plan_feet - plan_com,
                                  mass * xyz(knot.com_velocity))
    return TouchdownMomentum(float(states.time[before[-1]]), measured, planned, feet - com,
                             plan_feet - plan_com,
                             _capture_point_or_nan(measured, feet - com, mass, gravity),
                             _capture_point_or_nan(planned, plan_feet - plan_com, mass, gravity))


@dataclass
class LiftoffMomentum:
    """What the take-off left with: the CoM velocity and the angular momentum about the CoM
    (world axes) of the first state after lift-off, beside the plan's lift-off knot, and the
    flight's duration beside the plan's. In flight both are fixed (gravity changes v_z only),
    so a take-off short of them shows here before the landing does: the platform back flip's
    seven failures of five graph campaigns all left 0.08-0.11 m/s under the plan's v_z and
    0.2-0.3 kg m^2/s under its turn (-8.24..-8.30 against -8.53; the flips that stood had
    -8.46..-8.79), and touched down 8-12 ms early with the arms still swinging (the take-off's
    no-contact ticks braked the hips: docs/control_equations.md, take-off tracking)."""

    time: float                        # s, the state's
    com_velocity: np.ndarray           # (3,) m/s
    planned_com_velocity: np.ndarray
    angular_momentum: np.ndarray       # (3,) kg m^2/s about the CoM
    planned_angular_momentum: np.ndarray
    flight_duration: float | None      # s, lift-off to touchdown (None: no touchdown)
    planned_flight_duration: float

    def summary(self) -> str:
        flight = ('no touchdown' if self.flight_duration is None
                  else f'flight {self.flight_duration:.3f} s')
        return (f'lift-off CoM velocity (x y z) {signed(self.com_velocity, 3)} m/s, plan '
                f'{signed(self.planned_com_velocity, 3)}; angular momentum '
                f'{signed(self.angular_momentum, 2)} kg m^2/s, plan '
                f'{signed(self.planned_angular_momentum, 2)}; {flight}, plan '
                f'{self.planned_flight_duration:.3f} s')


def liftoff_momentum(run: RunData, states: StateArrays, pin_model=None,
                     settle_s: float = 0.002) -> LiftoffMomentum | None:
    """LiftoffMomentum of the first lift-off: the first state settle_s or more after it (the
    lift-off state itself may still carry the last push), against the plan's knot at its
    lift-off time; None without a lift-off, a plan or a state after it."""
    if run.liftoff is None or run.plan is None or not run.plan.knots:
        return None
    after = np.flatnonzero(states.time >= run.liftoff + settle_s)
    if after.size == 0:
        return None
    import pinocchio as pin
    model = pinocchio_model(pin_model)
    data = model.createData()
    flying = _pinocchio_state(states, after[0])
    if flying is None:
        return None
    momentum = pin.computeCentroidalMomentum(model, data, *flying)
    mass = pin.computeTotalMass(model)
    knot = min(run.plan.knots, key=lambda k: abs(k.time - run.plan.liftoff_time))
    flight = None if run.touchdown is None else float(run.touchdown - run.liftoff)
    return LiftoffMomentum(float(states.time[after[0]]), momentum.linear / mass,
                           xyz(knot.com_velocity), momentum.angular.copy(),
                           xyz(knot.centroidal_angular_momentum), flight,
                           float(run.plan.touchdown_time - run.plan.liftoff_time))


def _capture_point_or_nan(momentum, feet_offset, mass: float, gravity: float) -> np.ndarray:
    # A run that came down on anything but its feet has its CoM beside or under them: the
    # report shows NaN there rather than failing.
    try:
        return impact_capture_point(momentum, feet_offset, mass, gravity)
    except ValueError:
        return np.full(2, np.nan)


def centroidal_tracking(run: RunData, states: StateArrays, pin_model=None) -> CentroidalTracking:
    """Actual CoM / angular momentum over the run and the plan's knots in sim time."""
    com, momentum = centroidal_momentum(states, pin_model)
    knots = run.plan.knots
    start = run.plan_start if run.plan_start is not None else 0.0
    plan_time = np.asarray([k.time for k in knots], dtype=float) + start
    plan_com = np.asarray([xyz(k.com_position) for k in knots]).reshape(-1, 3)
    plan_h = np.asarray([xyz(k.centroidal_angular_momentum) for k in knots]).reshape(-1, 3)
    return CentroidalTracking(states.time, com, momentum[:, 3:], plan_time, plan_com, plan_h)


@dataclass
class ForceCurves:
    """Contact forces: landing-MPC plan (first step) against the sim's touch sensors."""

    mpc_time: np.ndarray    # (M,) s, the stamp of the state each solution answers
    mpc_force: np.ndarray   # (M, 4, 3) N, world
    mpc_ok: np.ndarray      # (M,) bool, success and not from the fallback
    time: np.ndarray        # (N,) s
    measured: np.ndarray    # (N, 4) N, normal force
    plan_time: np.ndarray   # (K,) s, planned take-off forces (knots), sim time
    plan_force: np.ndarray  # (K, 4, 3) N


def force_curves(run: RunData, states: StateArrays | None) -> ForceCurves:
    """MPC first-step forces, measured forces and planned forces (whichever are recorded)."""
    empty3 = np.zeros((0, NUM_CONTACTS, 3))
    mpc_time, mpc_force, mpc_ok = np.zeros(0), empty3, np.zeros(0, dtype=bool)
    if run.has(graph.MPC_SOLUTION):
        mpc = run.series[graph.MPC_SOLUTION]
        order = stamp_order(mpc)
        rows, ok = [], []
        for i in order:
            message = mpc.messages[i]
            values = np.asarray(message.contact_force, dtype=float)
            if values.size >= NUM_CONTACTS * 3:
                rows.append(values[:NUM_CONTACTS * 3].reshape(NUM_CONTACTS, 3))
            else:
                rows.append(np.full((NUM_CONTACTS, 3), np.nan))
            ok.append(bool(message.success) and not bool(message.from_fallback))
        mpc_time, mpc_force = mpc.publish_time_s[order], np.asarray(rows).reshape(-1, 4, 3)
        mpc_ok = np.asarray(ok, dtype=bool)
    time, measured = np.zeros(0), np.zeros((0, NUM_CONTACTS))
    if states is not None:
        time, measured = states.time, states.foot_force
    plan_time, plan_force = np.zeros(0), empty3
    if run.plan is not None and run.plan.knots:
        start = run.plan_start if run.plan_start is not None else 0.0
        plan_time = np.asarray([k.time for k in run.plan.knots], dtype=float) + start
        plan_force = np.asarray([[xyz(f) for f in k.contact_force]
                                 for k in run.plan.knots], dtype=float).reshape(-1, 4, 3)
    return ForceCurves(mpc_time, mpc_force, mpc_ok, time, measured, plan_time, plan_force)
