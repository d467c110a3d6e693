"""See a run: plots, pictures and a video of a motion run, from its bag alone (no ROS).

:func:`write_report` reads the bag of a run and writes into an output folder:

- ``torque.png``: applied torque (/joint_states effort) of every joint against the interval the
  actuator model allows at the recorded joint speed (/joint_states velocity) and bus voltage
  (/actuator_state), recomputed with the actuator library (the paper's Fig. 9);
- ``tracking_joints.png``: take-off tracking of the leg joints, WBIC command (/joint_command
  q_des) against the measured angles (/joint_states position);
- ``tracking_centroidal.png``: planned (/motion_plan knots) against actual CoM and centroidal
  angular momentum, the actual ones computed with Pinocchio from /robot_state (Fig. 8);
- ``timeline.png``: the phases (/control_phase) with their causes, bus voltage and battery power
  (/actuator_state), landing-MPC contact forces (/mpc_solution, first step) against the forces
  the sim measured (/robot_state foot_normal_force);
- ``keyframes.png`` (take-off to landing) and ``landing.png`` (the second after touchdown):
  strips of MuJoCo off-screen renders of the recorded states, side camera tracking the base
  (Fig. 1/7 style), and ``run.mp4`` (or ``run.gif``) of the whole run at real time;
- ``index.html`` showing all of it with the numbers of ``report.json`` (scripts/evaluate.py).

A bag without some topic gives every plot it can; :attr:`Report.missing_topics` and the page say
which topics were missing and which outputs were skipped. A path that is not a bag raises
:class:`~humanoid_recording.bag_reader.BagError`.

The computed curves (:class:`TorqueCurves`, :class:`JointTracking`, :class:`CentroidalTracking`,
:class:`ForceCurves`) are plain numpy arrays on :class:`Report`, for tests and notebooks.

:func:`planner_table` / :func:`write_planner_table` turn the records of
``scripts/dev/bench_planner.py --json`` into the paper's Table III (markdown and HTML).

Times are sim times (header stamps) throughout; plan times are shifted to sim time by the start
of the TAKEOFF phase (the controllers' plan clock), or, without /control_phase, by the measured
lift-off minus the planned one.
"""

from __future__ import annotations

import html
import json
import math
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from humanoid_description import graph
from humanoid_description.joints import (CONTACT_NAMES, JOINT_NAMES, LEG_JOINTS, NUM_CONTACTS,
                                         NUM_JOINTS)
from humanoid_description.model import GRAVITY
from humanoid_recording.bag_reader import Bag, BagError, TopicSeries, read_bag
from humanoid_recording.torque_quality import table_html as torque_table_html
from humanoid_recording.evaluation import (first_liftoff_and_touchdown, joint_matrix,
                                           quaternion_to_matrix, support_contacts)

# The topics a report reads, and what each output needs.
REPORT_TOPICS = (graph.ROBOT_STATE, graph.JOINT_STATES, graph.ACTUATOR_STATE, graph.JOINT_COMMAND,
                 graph.MOTION_PLAN, graph.CONTROL_PHASE, graph.MPC_SOLUTION)
OUTPUT_NEEDS = {
    'torque.png': (graph.JOINT_STATES, graph.ACTUATOR_STATE),
    'tracking_joints.png': (graph.JOINT_COMMAND, graph.JOINT_STATES),
    'tracking_centroidal.png': (graph.ROBOT_STATE, graph.MOTION_PLAN),
    'timeline.png': (),  # any of its panels; each panel names what it lacks
    'keyframes.png': (graph.ROBOT_STATE,),
    'landing.png': (graph.ROBOT_STATE,),
    'run.mp4': (graph.ROBOT_STATE,),
}
LEG_JOINT_INDICES = tuple(i for i, name in enumerate(JOINT_NAMES)
                          if name.split('_', 1)[1] in LEG_JOINTS)
PHASE_COLOURS = {'STAND': '#b0b0b0', 'TAKEOFF': '#4c72b0', 'FLIGHT': '#55a868',
                 'LANDING': '#dd8452', 'FALLEN': '#c44e52', 'DAMPING': '#8172b3'}
# Table III of the paper: planner solve time, s, (KD, AAKD).
PAPER_TABLE_III = {
    'spin180': (4.09, 4.67), 'forward_jump': (2.43, 3.10), 'lateral_jump': (2.98, 3.24),
    'frontflip': (3.35, 5.29), 'backflip': (6.51, 8.77),
}
# Periodic topics: a message stamped earlier than one logged before it is dropped (see
# _drop_out_of_order); the event topics (/motion_plan, /control_phase) are kept as they are.
PERIODIC_TOPICS = (graph.ROBOT_STATE, graph.JOINT_STATES, graph.ACTUATOR_STATE, graph.JOINT_COMMAND,
                   graph.MPC_SOLUTION)
# Margin of the motion window before the take-off starts, s.
WINDOW_LEAD_S = 0.3
# How long after touchdown the landing strip looks, s.
LANDING_STRIP_S = 1.2

# Robot colours: torso, left / right legs, left / right arms, feet.
_TORSO_RGBA = (0.22, 0.30, 0.55, 1.0)
_LEFT_LEG_RGBA = (0.93, 0.52, 0.16, 1.0)
_RIGHT_LEG_RGBA = (0.12, 0.58, 0.60, 1.0)
_LEFT_ARM_RGBA = (0.98, 0.74, 0.45, 1.0)
_RIGHT_ARM_RGBA = (0.50, 0.82, 0.82, 1.0)
_FOOT_RGBA = (0.12, 0.12, 0.14, 1.0)
ROBOT_GEOM_GROUP = 1  # robot geoms are drawn in group 1, the scene in group 0


# ------------------------------------------------------------------------------ the run's data

@dataclass
class PhaseSpan:
    """One phase of /control_phase: [start, end) in sim time and why it began."""

    name: str
    start: float
    end: float
    cause: str


@dataclass
class RunData:
    """The topics of a run that a report reads, and the run's key times (sim time, s)."""

    bag_path: Path
    series: dict[str, TopicSeries]
    missing_topics: list[str]
    unreadable: dict[str, str] = field(default_factory=dict)
    notes: list[str] = field(default_factory=list)
    plan: object = None
    phases: list[PhaseSpan] = field(default_factory=list)
    start_time: float = 0.0
    end_time: float = 0.0
    takeoff_start: float | None = None
    liftoff: float | None = None
    touchdown: float | None = None
    plan_start: float | None = None

    def has(self, *topics: str) -> bool:
        """Whether every topic is in the bag with at least one message."""
        return all(t in self.series and len(self.series[t]) for t in topics)

    def motion_window(self) -> tuple[float, float]:
        """From a little before the take-off starts to the end of the recording."""
        start = self.start_time
        if self.takeoff_start is not None:
            start = max(start, self.takeoff_start - WINDOW_LEAD_S)
        return start, max(self.end_time, start + 1e-3)

    def phase_at(self, time: float) -> str:
        """Name of the phase at a sim time ('' when unknown)."""
        for span in self.phases:
            if span.start <= time < span.end:
                return span.name
        return self.phases[-1].name if self.phases and time >= self.phases[-1].start else ''


def load_run(bag_path: str | os.PathLike) -> RunData:
    """Read the report's topics of a bag and find the run's key times.

    :raises BagError: when the path is not a bag.
    """
    bag = Bag(bag_path)
    present = [t for t in REPORT_TOPICS if t in bag.topics and bag.topics[t].message_count > 0]
    unreadable: dict[str, str] = {}
    try:
        series = read_bag(bag_path, present)
    except BagError:
        # One topic whose schema does not decode must not cost the others: read them one by one.
        series = {}
        for topic in present:
            try:
                series.update(read_bag(bag_path, [topic]))
            except BagError as error:
                unreadable[topic] = str(error)
    missing = [t for t in REPORT_TOPICS if t not in series]
    run = RunData(Path(bag_path), series, missing, unreadable)
    for topic in PERIODIC_TOPICS:
        if topic in series:
            series[topic], dropped = _drop_out_of_order(series[topic])
            if dropped:
                examples = ', '.join(f'{t:.3f} s' for t in dropped[:3])
                run.notes.append(f'{topic}: {len(dropped)} message(s) stamped earlier than a '
                                 f'message logged before them, left out (stamps {examples}'
                                 f'{", ..." if len(dropped) > 3 else ""})')
    _find_key_times(run)
    return run


def _drop_out_of_order(series: TopicSeries) -> tuple[TopicSeries, list[float]]:
    """The series without messages whose stamp is not later than every stamp logged before.

    A periodic publisher's stamps only grow; one that goes back (e.g. a state of sim time
    14.000 stamped 13.000 by a rounding slip) would be drawn at the wrong time. Returns the
    kept series and the stamps (s) left out.
    """
    stamps = series.publish_time_ns
    if stamps.size < 2:
        return series, []
    previous_max = np.maximum.accumulate(np.concatenate([[np.iinfo(np.int64).min],
                                                         stamps[:-1]]))
    keep = stamps > previous_max
    if keep.all():
        return series, []
    index = np.flatnonzero(keep)
    kept = TopicSeries(series.topic, series.type, series.log_time_ns[index], stamps[index],
                       [series.raw[i] for i in index],
                       [series.messages[i] for i in index] if series.messages else [])
    return kept, [float(t) * 1e-9 for t in stamps[~keep]]


def _find_key_times(run: RunData) -> None:
    times = [s.publish_time_s for s in run.series.values() if len(s)
             and s.topic not in (graph.MOTION_PLAN, graph.CONTROL_PHASE)]
    if times:
        run.start_time = float(min(t.min() for t in times))
        run.end_time = float(max(t.max() for t in times))
    if run.has(graph.MOTION_PLAN):
        run.plan = run.series[graph.MOTION_PLAN].messages[-1]
    if run.has(graph.CONTROL_PHASE):
        entries = sorted({(float(m.phase_start_time), m.phase_name, m.cause)
                          for m in run.series[graph.CONTROL_PHASE].messages})
        for i, (start, name, cause) in enumerate(entries):
            end = entries[i + 1][0] if i + 1 < len(entries) else max(run.end_time, start)
            run.phases.append(PhaseSpan(name, start, end, cause))
        run.end_time = max(run.end_time, run.phases[-1].start)
    if run.has(graph.ROBOT_STATE):
        state = run.series[graph.ROBOT_STATE]
        contacts = np.asarray(state.field('foot_contact'), dtype=bool)
        run.liftoff, run.touchdown = first_liftoff_and_touchdown(
            state.publish_time_s, contacts, support_contacts(state, run.plan))
    starts = {}
    for span in run.phases:
        starts.setdefault(span.name, span.start)
    run.takeoff_start = starts.get('TAKEOFF')
    if run.liftoff is None:
        run.liftoff = starts.get('FLIGHT')
    if run.touchdown is None:
        run.touchdown = starts.get('LANDING')
    if run.takeoff_start is not None:
        run.plan_start = run.takeoff_start
    elif run.plan is not None and run.liftoff is not None:
        run.plan_start = run.liftoff - float(run.plan.liftoff_time)
        run.takeoff_start = run.plan_start


# ------------------------------------------------------------------------------ computations

def _vectors(series: TopicSeries, path: str) -> np.ndarray:
    """(N, 3) of a geometry_msgs vector/point field."""
    return np.stack([np.asarray(series.field(f'{path}.{a}'), dtype=float) for a in 'xyz'], -1)


def _nearest(source_time: np.ndarray, target_time: np.ndarray) -> np.ndarray:
    """Index into sorted ``source_time`` of the sample nearest each ``target_time``."""
    right = np.clip(np.searchsorted(source_time, target_time), 1, len(source_time) - 1)
    left = right - 1
    if len(source_time) == 1:
        return np.zeros(len(target_time), dtype=int)
    choose_left = np.abs(target_time - source_time[left]) <= np.abs(source_time[right]
                                                                     - target_time)
    return np.where(choose_left, left, right)


def _sorted(series: TopicSeries) -> np.ndarray:
    """Order of a topic's messages by header stamp (they may be logged out of order)."""
    return np.argsort(series.publish_time_s, kind='stable')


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
    order = _sorted(actuator)
    time = actuator.publish_time_s[order]
    # The applied torque's interval was the model's at the step's start speed: recomputed at
    # the published (end) speed, an elbow whipped towards its no-load speed read 557 % of it.
    tau_min, tau_max, applied = (np.asarray(actuator.field(name), dtype=float)[order]
                                 for name in ('tau_min', 'tau_max', 'tau_applied'))
    bus = np.asarray(actuator.field('bus_voltage'), dtype=float)[order]
    j_order = _sorted(joints)
    velocity = joint_matrix(joints, 'velocity')[j_order][
        _nearest(joints.publish_time_s[j_order], time)]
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
    order = _sorted(command)
    q_des = joint_matrix(command, 'q_des')[order]
    kp = joint_matrix(command, 'kp')[order]
    mode = np.asarray([m.mode for m in command.messages])[order]
    q_des[(mode[:, None] != 0) | ~(kp > 0.0)] = np.nan
    joints = run.series[graph.JOINT_STATES]
    j_order = _sorted(joints)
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
    order = _sorted(state)
    quat = np.stack([np.asarray(state.field(f'base_pose.orientation.{a}'), dtype=float)
                     for a in 'wxyz'], -1)
    forces = np.asarray([np.resize(np.asarray(m.foot_normal_force, dtype=float), NUM_CONTACTS)
                         for m in state.messages])
    return StateArrays(
        state.publish_time_s[order], _vectors(state, 'base_pose.position')[order], quat[order],
        _vectors(state, 'base_twist.linear')[order], _vectors(state, 'base_twist.angular')[order],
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
    model = _pinocchio_model(pin_model)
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


def _pinocchio_model(pin_model=None):
    """pin_model, or the robot's (parsed from its URDF, ~0.1 s) when None."""
    from humanoid_description.model import load_pinocchio_model
    return pin_model if pin_model is not None else load_pinocchio_model()


def _xyz(vector) -> np.ndarray:
    """(3,) of a geometry_msgs Vector3 / Point."""
    return np.array([vector.x, vector.y, vector.z], dtype=float)


def _signed(values, digits: int) -> str:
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
        return (f'touchdown angular momentum about the feet (x y z) {_signed(self.measured, 2)} '
                f'kg m^2/s, plan {_signed(self.planned, 2)}; capture point (x y) '
                f'{_signed(self.capture_point, 3)} m from the feet, plan '
                f'{_signed(self.planned_capture_point, 3)}')


def impact_capture_point(momentum_about_feet, feet_offset, mass: float,
                         gravity: float = GRAVITY) -> np.ndarray:
    """(2,) m: where the linear inverted pendulum of the landing stops, from the feet's centre
    (x y, world), when the momentum about the feet L_c is the CoM's horizontal motion at the
    height h = -feet_offset_z over them (TouchdownMomentum). feet_offset: feet's centre - CoM."""
    momentum = np.asarray(momentum_about_feet, dtype=float)
    offset = np.asarray(feet_offset, dtype=float)
    height = -offset[2]
    if not (mass > 0.0 and height > 0.0):
        raise ValueError(f'need a positive mass and the CoM over the feet, got {mass}, {height}')
    speed = np.array([momentum[1], -momentum[0]]) / (mass * height)
    return -offset[:2] + speed * math.sqrt(height / gravity)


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
    model = _pinocchio_model(pin_model)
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
    measured = momentum.angular + np.cross(com - feet, momentum.linear)
    knot = min(run.plan.knots, key=lambda k: abs(k.time - run.plan.touchdown_time))
    plan_com, plan_feet = _xyz(knot.com_position), np.mean(
        [_xyz(p) for p in knot.contact_position], axis=0)
    planned = (_xyz(knot.centroidal_angular_momentum)
               + np.cross(plan_com - plan_feet, mass * _xyz(knot.com_velocity)))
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
        return (f'lift-off CoM velocity (x y z) {_signed(self.com_velocity, 3)} m/s, plan '
                f'{_signed(self.planned_com_velocity, 3)}; angular momentum '
                f'{_signed(self.angular_momentum, 2)} kg m^2/s, plan '
                f'{_signed(self.planned_angular_momentum, 2)}; {flight}, plan '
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
    model = _pinocchio_model(pin_model)
    data = model.createData()
    flying = _pinocchio_state(states, after[0])
    if flying is None:
        return None
    momentum = pin.computeCentroidalMomentum(model, data, *flying)
    mass = pin.computeTotalMass(model)
    knot = min(run.plan.knots, key=lambda k: abs(k.time - run.plan.liftoff_time))
    flight = None if run.touchdown is None else float(run.touchdown - run.liftoff)
    return LiftoffMomentum(float(states.time[after[0]]), momentum.linear / mass,
                           _xyz(knot.com_velocity), momentum.angular.copy(),
                           _xyz(knot.centroidal_angular_momentum), flight,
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
    plan_com = np.asarray([_xyz(k.com_position) for k in knots]).reshape(-1, 3)
    plan_h = np.asarray([_xyz(k.centroidal_angular_momentum) for k in knots]).reshape(-1, 3)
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
        order = _sorted(mpc)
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
        plan_force = np.asarray([[_xyz(f) for f in k.contact_force]
                                 for k in run.plan.knots], dtype=float).reshape(-1, 4, 3)
    return ForceCurves(mpc_time, mpc_force, mpc_ok, time, measured, plan_time, plan_force)


# ------------------------------------------------------------------------------ plots

def _pyplot():
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    return plt


def _shade_phases(ax, run: RunData, window: tuple[float, float], labels: bool = False) -> None:
    """Light background spans of the phases (and dotted lift-off / touchdown lines)."""
    for span in run.phases:
        start, end = max(span.start, window[0]), min(span.end, window[1])
        if end > start and span.name != 'STAND':
            ax.axvspan(start, end, color=PHASE_COLOURS.get(span.name, '#dddddd'), alpha=0.10,
                       lw=0, label=span.name if labels else None)
    for time in (run.liftoff, run.touchdown):
        if time is not None and window[0] <= time <= window[1]:
            ax.axvline(time, color='k', lw=0.6, ls=':')


def _mask(time: np.ndarray, window: tuple[float, float]) -> np.ndarray:
    return (time >= window[0]) & (time <= window[1])


def plot_torque(run: RunData, curves: TorqueCurves, path: Path) -> None:
    """Fig. 9: each joint's applied torque inside the model's interval over the motion."""
    plt = _pyplot()
    window = run.motion_window()
    keep = _mask(curves.time, window)
    time = curves.time[keep]
    utilisation = curves.utilisation()[keep]
    excess = curves.excess()[keep]
    # One column per limb (left leg, right leg, left arm, right arm), hip to ankle downwards.
    fig, axes = plt.subplots(5, 4, figsize=(17, 14), sharex=True)
    for ax in axes.ravel():
        ax.set_visible(False)
    for j in range(NUM_JOINTS):
        side, limb_row = divmod(j, len(JOINT_NAMES) // 2)
        leg = limb_row < len(LEG_JOINTS)
        ax = axes[limb_row if leg else limb_row - len(LEG_JOINTS), side + (0 if leg else 2)]
        ax.set_visible(True)
        ax.plot(time, curves.tau_max[keep, j], color='#c44e52', lw=0.9, label='limit')
        ax.plot(time, curves.tau_min[keep, j], color='#c44e52', lw=0.9)
        ax.plot(time, curves.applied[keep, j], color='#4c72b0', lw=0.8, label='applied')
        _shade_phases(ax, run, window)
        worst, over = _nanmax(utilisation[:, j]), _nanmax(excess[:, j])
        title = f'{JOINT_NAMES[j]}  max {100 * worst:.0f} % of limit'
        if over > 1e-6:
            title += f', {over:.2g} N m over'
        ax.set_title(title, fontsize=9, color='#c44e52' if worst >= 0.999 else 'k')
        ax.tick_params(labelsize=7, labelbottom=True)
        ax.grid(alpha=0.3)
        ax.set_ylabel('N m', fontsize=8)
    for ax in list(axes[-1, :2]) + list(axes[2, 2:]):
        ax.set_xlabel('sim time, s', fontsize=8)
    axes[0, 0].legend(fontsize=7, loc='upper right')
    fig.suptitle('Joint torque against the interval the sim clipped it to: the actuator model '
                 'at the step\'s joint speed and bus voltage (dotted: lift-off, touchdown)',
                 fontsize=11)
    fig.subplots_adjust(left=0.045, right=0.99, bottom=0.04, top=0.945, hspace=0.38,
                        wspace=0.22)
    fig.savefig(path, dpi=90)
    plt.close(fig)


def _nanmax(values: np.ndarray) -> float:
    """Largest finite value (NaN when there is none), without numpy's all-NaN warning."""
    finite = values[np.isfinite(values)]
    return float(finite.max()) if finite.size else float('nan')


def _takeoff_window(run: RunData, lead: float = 0.1) -> tuple[float, float]:
    """Take-off start to a little after touchdown (or the plan's end)."""
    start = run.takeoff_start if run.takeoff_start is not None else run.start_time
    end = run.touchdown
    if end is None and run.plan is not None and run.plan_start is not None:
        end = run.plan_start + float(run.plan.touchdown_time)
    if end is None:
        end = run.end_time
    return max(run.start_time, start - lead), min(run.end_time, end + lead)


def plot_joint_tracking(run: RunData, tracking: JointTracking, path: Path) -> None:
    """Fig. 8 (joints): commanded and measured angles of the leg joints during take-off."""
    plt = _pyplot()
    window = _takeoff_window(run)
    cmd = _mask(tracking.command_time, window)
    meas = _mask(tracking.time, window)
    fig, axes = plt.subplots(2, 5, figsize=(16, 6), sharex=True)
    for ax, j in zip(axes.ravel(), LEG_JOINT_INDICES):
        ax.plot(tracking.command_time[cmd], np.degrees(tracking.q_des[cmd, j]), color='#dd8452',
                lw=1.2, ls='--', label='commanded (WBIC q_des)')
        ax.plot(tracking.time[meas], np.degrees(tracking.q[meas, j]), color='#4c72b0', lw=1.0,
                label='measured')
        _shade_phases(ax, run, window)
        error = _tracking_error(tracking, j, window)
        ax.set_title(f'{JOINT_NAMES[j]}  rms err {error:.1f} deg', fontsize=9)
        _at_least(ax, 5.0)
        ax.tick_params(labelsize=7)
        ax.grid(alpha=0.3)
    for ax in axes[:, 0]:
        ax.set_ylabel('deg', fontsize=8)
    for ax in axes[-1]:
        ax.set_xlabel('sim time, s', fontsize=8)
    axes[0, 0].legend(fontsize=7)
    fig.suptitle('Take-off tracking of the leg joints (shaded: TAKEOFF, FLIGHT, LANDING; '
                 'dotted: lift-off, touchdown)', fontsize=11)
    fig.subplots_adjust(left=0.045, right=0.99, bottom=0.09, top=0.89, hspace=0.3,
                        wspace=0.22)
    fig.savefig(path, dpi=90)
    plt.close(fig)


def _tracking_error(tracking: JointTracking, joint: int, window: tuple[float, float]) -> float:
    """RMS of commanded minus measured angle (deg), measured taken at the command stamps."""
    keep = _mask(tracking.command_time, window) & np.isfinite(tracking.q_des[:, joint])
    if not keep.any() or tracking.time.size == 0:
        return float('nan')
    measured = tracking.q[_nearest(tracking.time, tracking.command_time[keep]), joint]
    error = tracking.q_des[keep, joint] - measured
    error = error[np.isfinite(error)]
    return float(np.degrees(np.sqrt(np.mean(error ** 2)))) if error.size else float('nan')


def plot_centroidal(run: RunData, tracking: CentroidalTracking, path: Path) -> None:
    """Fig. 8 (centroidal): planned against actual CoM and angular momentum about the CoM."""
    plt = _pyplot()
    window = _takeoff_window(run, lead=0.1)
    if tracking.plan_time.size:
        window = (max(run.start_time, min(window[0], tracking.plan_time[0] - 0.1)),
                  min(run.end_time, max(window[1], tracking.plan_time[-1] + 0.1)))
    keep = _mask(tracking.time, window)
    fig, axes = plt.subplots(2, 3, figsize=(15, 7), sharex=True)
    rows = ((tracking.com, tracking.plan_com, 'CoM', 'm', 0.05),
            (tracking.angular_momentum, tracking.plan_angular_momentum,
             'centroidal angular momentum', 'kg m$^2$/s', 0.2))
    for r, (actual, planned, name, unit, min_span) in enumerate(rows):
        for a, axis in enumerate('xyz'):
            ax = axes[r, a]
            ax.plot(tracking.plan_time, planned[:, a], 'o--', color='#dd8452', ms=3, lw=1.2,
                    label='planned (/motion_plan)')
            ax.plot(tracking.time[keep], actual[keep, a], color='#4c72b0', lw=1.0,
                    label='actual (Pinocchio, /robot_state)')
            _shade_phases(ax, run, window)
            ax.set_title(f'{name} {axis}', fontsize=10)
            _at_least(ax, min_span)
            ax.set_ylabel(unit, fontsize=8)
            ax.tick_params(labelsize=7)
            ax.grid(alpha=0.3)
    for ax in axes[-1]:
        ax.set_xlabel('sim time, s', fontsize=8)
    axes[0, 0].legend(fontsize=7)
    fig.suptitle('Take-off tracking: CoM and centroidal angular momentum (world frame)',
                 fontsize=11)
    fig.subplots_adjust(left=0.06, right=0.99, bottom=0.08, top=0.9, hspace=0.25,
                        wspace=0.25)
    fig.savefig(path, dpi=90)
    plt.close(fig)


def _at_least(ax, span: float) -> None:
    """Widen the y range to at least ``span`` (noise is not magnified into a curve)."""
    low, high = ax.get_ylim()
    if high - low < span:
        middle = 0.5 * (low + high)
        ax.set_ylim(middle - span / 2, middle + span / 2)


def plot_timeline(run: RunData, forces: ForceCurves, path: Path) -> list[str]:
    """Phases, bus voltage, battery power and contact forces on one time axis.

    Returns the notes of panels that had no data (e.g. 'no /mpc_solution').
    """
    plt = _pyplot()
    window = run.motion_window()
    notes = []
    fig, axes = plt.subplots(3 + NUM_CONTACTS, 1, figsize=(13, 15), sharex=True,
                             gridspec_kw={'height_ratios': [0.8, 1, 1] + [1] * NUM_CONTACTS})
    ax = axes[0]
    if run.phases:
        for span in run.phases:
            start, end = max(span.start, window[0]), min(span.end, window[1])
            if end < start:
                continue
            ax.barh(0, max(end - start, 1e-3), left=start, height=0.6,
                    color=PHASE_COLOURS.get(span.name, '#dddddd'))
        # Labels of phases that start close together go on the next of three rows.
        width = max(window[1] - window[0], 1e-9)
        previous, row = -np.inf, 0
        for span in (s for s in run.phases if s.end >= window[0]):
            left = max(span.start, window[0])
            row = 0 if (left - previous) / width > 0.2 else (row + 1) % 3
            previous = left
            ax.text(left + 0.002 * width, 0.42 + 0.3 * row, f'{span.name} @ {span.start:.3f} s',
                    fontsize=8, va='bottom')
            ax.text(left + 0.002 * width, -0.42 - 0.3 * row, span.cause, fontsize=7, va='top',
                    clip_on=True, color='#333333')
        ax.set_ylim(-1.5, 1.4)
    else:
        notes.append('no /control_phase: no phases')
        _no_data(ax, 'no /control_phase in the bag')
    ax.set_yticks([])
    ax.set_title('Timeline. Phases (/control_phase: name @ start, cause below)', fontsize=10)
    if run.has(graph.ACTUATOR_STATE):
        actuator = run.series[graph.ACTUATOR_STATE]
        order = _sorted(actuator)
        time = actuator.publish_time_s[order]
        keep = _mask(time, window)
        bus = np.asarray(actuator.field('bus_voltage'), dtype=float)[order]
        power = np.asarray(actuator.field('battery_power'), dtype=float)[order]
        axes[1].plot(time[keep], bus[keep], color='#4c72b0', lw=1.0)
        axes[1].axhline(30.0, color='#c44e52', lw=0.8, ls='--', label='50 % floor (30 V)')
        axes[1].legend(fontsize=7)
        axes[2].plot(time[keep], power[keep], color='#dd8452', lw=1.0)
    else:
        notes.append('no /actuator_state: no bus voltage, battery power')
        _no_data(axes[1], 'no /actuator_state in the bag')
        _no_data(axes[2], 'no /actuator_state in the bag')
    axes[1].set_ylabel('bus voltage, V', fontsize=8)
    axes[2].set_ylabel('battery power, W', fontsize=8)
    if not forces.mpc_time.size:
        notes.append('no /mpc_solution: no MPC forces')
    if not forces.time.size:
        notes.append('no /robot_state: no measured contact forces')
    for c in range(NUM_CONTACTS):
        ax = axes[3 + c]
        keep = _mask(forces.time, window)
        if forces.time.size:
            ax.plot(forces.time[keep], forces.measured[keep, c], color='#4c72b0', lw=0.9,
                    label='measured normal (touch sensor)')
        if forces.plan_time.size:
            plan_keep = _mask(forces.plan_time, window)
            ax.plot(forces.plan_time[plan_keep], forces.plan_force[plan_keep, c, 2], '--',
                    color='#999999', lw=1.0, label='planned f$_z$ (take-off knots)')
        if forces.mpc_time.size:
            mpc_keep = _mask(forces.mpc_time, window)
            ax.step(forces.mpc_time[mpc_keep], forces.mpc_force[mpc_keep, c, 2], where='post',
                    color='#dd8452', lw=1.2, label='MPC f$_z$ (first step)')
            ok = mpc_keep & forces.mpc_ok
            ax.plot(forces.mpc_time[ok], forces.mpc_force[ok, c, 2], 'o', color='#dd8452',
                    ms=3)
            bad = mpc_keep & ~forces.mpc_ok
            if bad.any():
                ax.plot(forces.mpc_time[bad], forces.mpc_force[bad, c, 2], 'x', color='#c44e52',
                        ms=5, label='MPC failed / fallback')
        if not forces.time.size and not forces.mpc_time.size:
            _no_data(ax, 'no /robot_state and no /mpc_solution in the bag')
        ax.set_ylabel(f'{CONTACT_NAMES[c]}, N', fontsize=8)
    if axes[3].get_legend_handles_labels()[0]:
        axes[3].legend(fontsize=7, loc='upper right')
    for ax in axes[1:]:
        _shade_phases(ax, run, window)
        ax.grid(alpha=0.3)
        ax.tick_params(labelsize=7)
    axes[-1].set_xlabel('sim time, s', fontsize=8)
    axes[0].set_xlim(*window)
    fig.subplots_adjust(left=0.07, right=0.99, bottom=0.035, top=0.975, hspace=0.2)
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return notes


def _no_data(ax, text: str) -> None:
    ax.text(0.5, 0.5, text, transform=ax.transAxes, ha='center', va='center', fontsize=10,
            color='#c44e52')


# ------------------------------------------------------------------------------ rendering

def build_render_model(scene: str = 'flat', scene_height: float | None = None,
                       max_size: tuple[int, int] = (640, 480)):
    """The sim's MuJoCo model dressed for pictures: coloured robot geoms (group 1), checker
    floor, sky, a shadow-casting light that follows the robot.

    Only the look changes; bodies, joints and geoms are those of
    ``humanoid_description.model.build_mujoco_spec`` (the collision geoms are what you see).
    """
    import mujoco

    from humanoid_description.model import build_mujoco_spec
    spec = build_mujoco_spec(scene, scene_height)
    spec.compiler.discardvisual = False  # keep the textures and materials added here
    spec.add_texture(name='report_checker', type=mujoco.mjtTexture.mjTEXTURE_2D,
                     builtin=mujoco.mjtBuiltin.mjBUILTIN_CHECKER, rgb1=[0.80, 0.82, 0.84],
                     rgb2=[0.58, 0.61, 0.64], width=256, height=256)
    spec.add_texture(name='report_sky', type=mujoco.mjtTexture.mjTEXTURE_SKYBOX,
                     builtin=mujoco.mjtBuiltin.mjBUILTIN_GRADIENT, rgb1=[0.70, 0.80, 0.92],
                     rgb2=[0.97, 0.98, 1.0], width=64, height=384)
    floor = spec.add_material(name='report_floor', texrepeat=[2, 2], texuniform=True,
                              reflectance=0.0)
    floor.textures[mujoco.mjtTextureRole.mjTEXROLE_RGB] = 'report_checker'
    for geom in spec.geoms:
        body = geom.parent.name
        if body == 'world':
            if geom.name == 'ground':
                geom.material = 'report_floor'
                geom.rgba = [1, 1, 1, 1]
            continue
        geom.group = ROBOT_GEOM_GROUP
        geom.rgba = list(_robot_colour(body))
    for light in spec.lights:
        light.castshadow = False
        light.diffuse = [0.25, 0.25, 0.25]
        light.specular = [0.05, 0.05, 0.05]
    spec.worldbody.add_light(name='report_key', pos=[0.8, -2.0, 3.0], dir=[-0.25, 0.55, -0.8],
                             diffuse=[0.55, 0.55, 0.55], specular=[0.15, 0.15, 0.15],
                             castshadow=True, cutoff=45, exponent=1,
                             mode=mujoco.mjtCamLight.mjCAMLIGHT_TRACKCOM)
    spec.visual.headlight.ambient = [0.35, 0.35, 0.35]
    spec.visual.headlight.diffuse = [0.30, 0.30, 0.30]
    spec.visual.headlight.specular = [0.0, 0.0, 0.0]
    spec.visual.global_.offwidth = max(int(max_size[0]), 64)
    spec.visual.global_.offheight = max(int(max_size[1]), 64)
    spec.visual.quality.shadowsize = 2048
    return spec.compile()


def _robot_colour(body: str) -> tuple[float, ...]:
    if 'foot' in body or 'toe' in body or 'heel' in body:
        return _FOOT_RGBA
    left = body.startswith('left')
    if 'arm' in body or 'shoulder' in body or 'elbow' in body:
        return _LEFT_ARM_RGBA if left else _RIGHT_ARM_RGBA
    if body.startswith(('left', 'right')):
        return _LEFT_LEG_RGBA if left else _RIGHT_LEG_RGBA
    return _TORSO_RGBA


class RunRenderer:
    """Off-screen renders of recorded states: side camera (from -y, x to the right) looking at
    the base. Use as a context manager (frees the GL context)."""

    def __init__(self, scene: str = 'flat', scene_height: float | None = None,
                 width: int = 480, height: int = 360, distance: float = 1.8,
                 elevation: float = -8.0, fast: bool = False) -> None:
        import mujoco
        self._mujoco = mujoco
        self.model = build_render_model(scene, scene_height, (width, height))
        if fast:  # video frames: cheaper shadows and no multisampling (software GL)
            self.model.vis.quality.shadowsize = 1024
            self.model.vis.quality.offsamples = 0
        self.data = mujoco.MjData(self.model)
        self.renderer = mujoco.Renderer(self.model, int(height), int(width))
        self.camera = mujoco.MjvCamera()
        self.camera.type = mujoco.mjtCamera.mjCAMERA_FREE
        self.camera.azimuth = 90.0
        self.camera.elevation = elevation
        self.camera.distance = distance
        self.option = mujoco.MjvOption()
        self.option.sitegroup[:] = 0  # the touch-sensor zones are not part of the robot
        self._qpos_adr = np.array([self.model.jnt_qposadr[self.model.joint(n).id]
                                   for n in JOINT_NAMES])
        free = [j for j in range(self.model.njnt)
                if self.model.jnt_type[j] == mujoco.mjtJoint.mjJNT_FREE]
        self._free_adr = int(self.model.jnt_qposadr[free[0]])

    def render(self, position, quat_wxyz, joints, lookat, show_robot: bool = True) -> np.ndarray:
        """One RGB frame (height, width, 3) uint8 of the robot in that state."""
        mujoco = self._mujoco
        qpos = self.data.qpos
        qpos[self._free_adr:self._free_adr + 3] = position
        quat = np.asarray(quat_wxyz, dtype=float)
        qpos[self._free_adr + 3:self._free_adr + 7] = quat / max(np.linalg.norm(quat), 1e-12)
        qpos[self._qpos_adr] = np.nan_to_num(np.asarray(joints, dtype=float))
        mujoco.mj_forward(self.model, self.data)
        self.camera.lookat[:] = lookat
        self.option.geomgroup[ROBOT_GEOM_GROUP] = 1 if show_robot else 0
        self.renderer.update_scene(self.data, self.camera, self.option)
        return self.renderer.render().copy()

    def close(self) -> None:
        """Free the GL context."""
        if self.renderer is not None:
            self.renderer.close()
            self.renderer = None

    def __enter__(self) -> RunRenderer:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def _scene_of(run: RunData) -> tuple[str, float | None]:
    from humanoid_description.model import SCENES
    plan = run.plan
    if plan is None or plan.scene not in SCENES:
        return 'flat', None
    return plan.scene, (float(plan.scene_height) or None)


def _lookat_height(states: StateArrays) -> float:
    """One camera height for the whole run (the ground stays put in the frame)."""
    return float(np.clip(0.8 * np.median(states.position[:, 2]), 0.3, 1.2))


def iter_renders(run: RunData, states: StateArrays, times, width: int, height: int,
                 fast: bool = False):
    """Frames of the recorded state nearest each sim time, one at a time (one GL context);
    the camera tracks the base x, y at one height for the whole run."""
    scene, scene_height = _scene_of(run)
    index = _nearest(states.time, np.asarray(times, dtype=float))
    z = _lookat_height(states)
    with RunRenderer(scene, scene_height, width, height, fast=fast) as renderer:
        for i in index:
            lookat = [states.position[i, 0], states.position[i, 1], z]
            yield renderer.render(states.position[i], states.quat_wxyz[i], states.q[i], lookat)


def render_states(run: RunData, states: StateArrays, times, width: int, height: int,
                  fast: bool = False) -> list[np.ndarray]:
    """All frames of :func:`iter_renders` as a list (for a few keyframes)."""
    return list(iter_renders(run, states, times, width, height, fast))


def keyframe_times(run: RunData, count: int = 8) -> np.ndarray:
    """``count`` sim times from the take-off start to a little after touchdown."""
    start = run.takeoff_start if run.takeoff_start is not None else run.start_time
    end = run.touchdown + 0.15 if run.touchdown is not None else run.end_time
    if run.touchdown is None and run.plan is not None and run.plan_start is not None:
        end = run.plan_start + float(run.plan.touchdown_time) + 0.15
    start = max(start, run.start_time)
    end = min(max(end, start), run.end_time)
    return np.linspace(start, end, count)


def landing_times(run: RunData, count: int = 8) -> np.ndarray:
    """``count`` sim times over the :data:`LANDING_STRIP_S` after touchdown (or the end)."""
    start = run.touchdown if run.touchdown is not None else max(
        run.start_time, run.end_time - LANDING_STRIP_S)
    end = min(start + LANDING_STRIP_S, run.end_time)
    return np.linspace(start, max(start, end), count)


def save_strip(run: RunData, frames: list[np.ndarray], times, path: Path, title: str) -> None:
    """Frames side by side, each titled with its sim time and phase."""
    plt = _pyplot()
    height, width = frames[0].shape[:2]
    scale = 1.0 / 90.0
    fig, axes = plt.subplots(1, len(frames), figsize=(len(frames) * width * scale,
                                                      height * scale + 0.7))
    for ax, frame, time in zip(np.atleast_1d(axes), frames, times):
        ax.imshow(frame)
        ax.set_axis_off()
        phase = run.phase_at(float(time))
        ax.set_title(f't = {time:.3f} s\n{phase}', fontsize=9,
                     color=PHASE_COLOURS.get(phase, 'k') if phase != 'STAND' else 'k')
    fig.suptitle(title, fontsize=10)
    fig.subplots_adjust(left=0.005, right=0.995, bottom=0.01, top=1 - 0.7 / (
        height * scale + 0.7), wspace=0.02)
    fig.savefig(path, dpi=90)
    plt.close(fig)


def _phase_bar(run: RunData, width: int, rows: int = 6) -> np.ndarray:
    """A (rows, width, 3) strip coloured by phase over the whole run (for video frames)."""
    bar = np.full((rows, width, 3), 200, dtype=np.uint8)
    span = max(run.end_time - run.start_time, 1e-9)
    for phase in run.phases:
        a = int((max(phase.start, run.start_time) - run.start_time) / span * width)
        b = int((min(phase.end, run.end_time) - run.start_time) / span * width)
        colour = PHASE_COLOURS.get(phase.name, '#dddddd').lstrip('#')
        bar[:, max(a, 0):max(b, a + 1)] = [int(colour[k:k + 2], 16) for k in (0, 2, 4)]
    return bar


def write_video(run: RunData, states: StateArrays, path: Path, width: int = 480,
                height: int = 360, fps: float = 30.0) -> Path:
    """The whole run at real time (state nearest each frame time) as MP4 (imageio-ffmpeg);
    a 10 fps GIF when ffmpeg is not there. Frames are streamed, never all in memory.

    Each frame has a bar at the bottom: the phases over the run and a white mark at now.
    Returns the path written (``.mp4`` or ``.gif``).
    """
    width, height = _even(width), _even(height)
    writer, written, fps = _video_writer(Path(path), fps)
    times = np.arange(states.time[0], states.time[-1] + 1e-9, 1.0 / fps)
    bar = _phase_bar(run, width)
    span = max(run.end_time - run.start_time, 1e-9)
    with writer:
        for frame, time in zip(iter_renders(run, states, times, width, height, fast=True),
                               times):
            mark = int(np.clip((time - run.start_time) / span * (width - 1), 0, width - 1))
            frame[-bar.shape[0]:] = bar
            frame[-bar.shape[0]:, max(mark - 1, 0):mark + 2] = 255
            writer.append_data(frame)
    return written


def _video_writer(path: Path, fps: float):
    """(imageio writer, path, fps): MP4 through imageio-ffmpeg, else a GIF."""
    import imageio.v2 as imageio
    try:
        import imageio_ffmpeg
        imageio_ffmpeg.get_ffmpeg_exe()
        writer = imageio.get_writer(str(path), format='FFMPEG', fps=fps, codec='libx264',
                                    macro_block_size=2, pixelformat='yuv420p',
                                    ffmpeg_log_level='error')
        return writer, path, fps
    except (ImportError, RuntimeError, OSError, ValueError):
        gif = path.with_suffix('.gif')
        return imageio.get_writer(str(gif), mode='I', duration=100, loop=0), gif, 10.0


def _even(value: int) -> int:
    return max(16, int(value) // 2 * 2)


# ------------------------------------------------------------------------------ the report

@dataclass
class Report:
    """What :func:`write_report` wrote and computed."""

    out_dir: Path
    files: dict[str, Path] = field(default_factory=dict)
    missing_topics: list[str] = field(default_factory=list)
    skipped: dict[str, str] = field(default_factory=dict)  # output -> why
    notes: list[str] = field(default_factory=list)
    torque: TorqueCurves | None = None
    joints: JointTracking | None = None
    centroidal: CentroidalTracking | None = None
    forces: ForceCurves | None = None
    touchdown: TouchdownMomentum | None = None
    liftoff: LiftoffMomentum | None = None
    keyframe_times: np.ndarray | None = None
    keyframes: list[np.ndarray] = field(default_factory=list)
    run: RunData | None = None

    def missing_line(self) -> str:
        """One line naming the missing topics and what could not be made ('' if none)."""
        if not self.missing_topics and not self.skipped:
            return ''
        parts = [f'missing topics {", ".join(self.missing_topics) or "none"}']
        if self.skipped:
            parts.append('skipped ' + ', '.join(sorted(self.skipped)))
        return 'report: ' + '; '.join(parts)


def write_report(bag_path, out_dir, actuator_model=None, report_json=None,
                 frame_size: tuple[int, int] = (320, 400), video_size: tuple[int, int] = (480, 360),
                 fps: float = 30.0, video: bool = True, keyframe_count: int = 8) -> Report:
    """Write every plot, picture and the video a bag allows, and index.html, into out_dir.

    :param report_json: path of the run's report.json (scripts/evaluate.py) to show, if any.
    :param frame_size: (width, height) of one keyframe render.
    :raises BagError: when bag_path is not a bag.
    """
    run = load_run(bag_path)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    report = Report(out, missing_topics=list(run.missing_topics), run=run)
    for topic, error in run.unreadable.items():
        report.notes.append(f'{topic} did not decode: {error}')
    report.notes += run.notes
    if actuator_model is None:
        from humanoid_actuators import load_default_model
        actuator_model = load_default_model()

    def skip_unless(name: str) -> bool:
        lacking = [t for t in OUTPUT_NEEDS[name] if not run.has(t)]
        if lacking:
            report.skipped[name] = 'needs ' + ', '.join(lacking)
        return not lacking

    if skip_unless('torque.png'):
        report.torque = torque_curves(run, actuator_model)
        plot_torque(run, report.torque, out / 'torque.png')
        report.files['torque.png'] = out / 'torque.png'
    if skip_unless('tracking_joints.png'):
        report.joints = joint_tracking(run)
        plot_joint_tracking(run, report.joints, out / 'tracking_joints.png')
        report.files['tracking_joints.png'] = out / 'tracking_joints.png'
    states = state_arrays(run) if run.has(graph.ROBOT_STATE) else None
    pin_model = _pinocchio_model() if states is not None else None
    if skip_unless('tracking_centroidal.png'):
        if run.plan.knots:
            report.centroidal = centroidal_tracking(run, states, pin_model)
            plot_centroidal(run, report.centroidal, out / 'tracking_centroidal.png')
            report.files['tracking_centroidal.png'] = out / 'tracking_centroidal.png'
        else:
            report.skipped['tracking_centroidal.png'] = 'the /motion_plan has no knots'
    if states is not None:
        report.touchdown = touchdown_momentum(run, states, pin_model)
        report.liftoff = liftoff_momentum(run, states, pin_model)
    report.forces = force_curves(run, states)
    plot_timeline(run, report.forces, out / 'timeline.png')  # its panels name what they lack
    report.files['timeline.png'] = out / 'timeline.png'
    if states is not None:
        width, height = frame_size
        report.keyframe_times = keyframe_times(run, keyframe_count)
        report.keyframes = render_states(run, states, report.keyframe_times, width, height)
        save_strip(run, report.keyframes, report.keyframe_times, out / 'keyframes.png',
                   'Take-off to landing (side view from -y, camera follows the base)')
        report.files['keyframes.png'] = out / 'keyframes.png'
        times = landing_times(run, keyframe_count)
        save_strip(run, render_states(run, states, times, width, height), times,
                   out / 'landing.png', f'The {times[-1] - times[0]:.1f} s after touchdown')
        report.files['landing.png'] = out / 'landing.png'
        if video:
            written = write_video(run, states, out / 'run.mp4', *video_size, fps=fps)
            report.files[written.name] = written
    else:
        for name in ('keyframes.png', 'landing.png', 'run.mp4'):
            skip_unless(name)
    numbers = _load_json(report_json) if report_json else None
    write_index(report, numbers, out / 'index.html')
    report.files['index.html'] = out / 'index.html'
    return report


def _load_json(path) -> dict | None:
    try:
        with open(path, encoding='utf-8') as stream:
            return json.load(stream)
    except (OSError, ValueError):
        return None


# ------------------------------------------------------------------------------ index.html

_CSS = """body{font-family:sans-serif;margin:1.5em;max-width:1700px;color:#222}
h1{margin-bottom:.2em}table{border-collapse:collapse;margin:.5em 0}
td,th{border:1px solid #ccc;padding:2px 8px;font-size:13px;text-align:left}
.ok{background:#dff0d8}.bad{background:#f2dede}.warn{background:#fcf8e3;padding:.5em;
border:1px solid #e0c97f}img{max-width:100%;border:1px solid #ddd;margin:.3em 0}
.num{font-family:monospace}"""


def _fmt(value) -> str:
    if isinstance(value, bool) or value is None:
        return str(value)
    if isinstance(value, float):
        return f'{value:.4g}' if math.isfinite(value) else str(value)
    if isinstance(value, (list, tuple)):
        return '[' + ', '.join(_fmt(v) for v in value) + ']'
    return str(value)


def _numbers_html(numbers: dict) -> str:
    parts = []
    success = numbers.get('success')
    verdict = 'SUCCESS' if success else 'FAILED'
    parts.append(f'<p class="{"ok" if success else "bad"}" style="padding:.4em">'
                 f'<b>{verdict}</b> (scripts/evaluate.py)'
                 + (f': failed {", ".join(map(html.escape, numbers.get("failed_checks", [])))}'
                    if not success and numbers.get('failed_checks') else '') + '</p>')
    checks = numbers.get('checks') or {}
    if checks:
        parts.append('<table><tr><th>check</th><th>result</th></tr>' + ''.join(
            f'<tr class="{"ok" if ok else "bad"}"><td>{html.escape(name)}</td>'
            f'<td>{"pass" if ok else "FAIL"}</td></tr>' for name, ok in checks.items())
            + '</table>')
    rows = []
    for name, value in sorted(numbers.items()):
        if name in ('checks', 'success', 'failed_checks', 'torque_quality_per_joint'):
            continue
        if isinstance(value, dict):
            for sub, subvalue in sorted(value.items()):
                rows.append((f'{name}.{sub}', subvalue))
        else:
            rows.append((name, value))
    parts.append('<table><tr><th>figure</th><th>value</th></tr>' + ''.join(
        f'<tr><td>{html.escape(name)}</td><td class="num">{html.escape(_fmt(value))}</td></tr>'
        for name, value in rows) + '</table>')
    return '\n'.join(parts)


def _liftoff_html(liftoff: LiftoffMomentum | None) -> str:
    if liftoff is None:
        return '<p>no lift-off in the recording (or no plan)</p>'
    rows = [('CoM velocity (m/s)', _signed(liftoff.com_velocity, 3),
             _signed(liftoff.planned_com_velocity, 3)),
            ('angular momentum about the CoM (kg m&sup2;/s)',
             _signed(liftoff.angular_momentum, 2), _signed(liftoff.planned_angular_momentum, 2)),
            ('flight (s)', 'no touchdown' if liftoff.flight_duration is None
             else f'{liftoff.flight_duration:.3f}', f'{liftoff.planned_flight_duration:.3f}')]
    cells = ''.join(f'<tr><td>{label}</td><td>{measured}</td><td>{planned}</td></tr>'
                    for label, measured, planned in rows)
    return (f'<p>The state at {liftoff.time:.3f} s against the plan\'s lift-off knot: in '
            'flight both are fixed but for gravity on v_z.</p><table><tr><th></th>'
            f'<th>measured (x y z)</th><th>plan</th></tr>{cells}</table>')


def _touchdown_html(touchdown: TouchdownMomentum | None) -> str:
    if touchdown is None:
        return '<p>no touchdown in the recording (or no plan)</p>'
    rows = [('about the feet L_c (kg m&sup2;/s)', touchdown.measured, touchdown.planned),
            ('feet - CoM (m)', touchdown.feet_offset, touchdown.planned_feet_offset),
            ('capture point from the feet, x y (m)', touchdown.capture_point,
             touchdown.planned_capture_point)]
    cells = ''.join(f'<tr><td>{label}</td><td>{_signed(measured, 3)}</td>'
                    f'<td>{_signed(planned, 3)}</td></tr>' for label, measured, planned in rows)
    return ('<p>What the impact hands to the landing: L_c = L_G + (r_G - r_c) &times; m v_G '
            f'of the state at {touchdown.time:.3f} s about the feet\'s centre once down, '
            'x y z in the world; the capture point is where the linear inverted pendulum with '
            'that momentum as CoM speed stops: the landing can stop it only inside the feet '
            '(heel to toe about -0.067..+0.067 m).</p>'
            '<table><tr><th></th><th>measured</th><th>plan</th></tr>'
            + cells + '</table>')


def write_index(report: Report, numbers: dict | None, path: Path) -> None:
    """One page with the numbers, the missing topics, every picture and the video."""
    run = report.run
    plan = run.plan if run is not None else None
    title = f'{plan.motion} ({plan.mode})' if plan is not None else 'run'
    body = [f'<h1>{html.escape(title)}</h1>',
            f'<p>bag: <code>{html.escape(str(run.bag_path))}</code>; sim time '
            f'{run.start_time:.3f} to {run.end_time:.3f} s'
            + (f'; take-off starts {run.takeoff_start:.3f} s' if run.takeoff_start is not None
               else '')
            + (f', lift-off {run.liftoff:.3f} s' if run.liftoff is not None else '')
            + (f', touchdown {run.touchdown:.3f} s' if run.touchdown is not None else '')
            + '</p>']
    if report.missing_topics or report.skipped:
        items = []
        if report.missing_topics:
            items.append('missing topics: ' + ', '.join(
                f'<code>{html.escape(t)}</code>' for t in report.missing_topics))
        items += [f'not made: <b>{html.escape(name)}</b> ({html.escape(why)})'
                  for name, why in sorted(report.skipped.items())]
        body.append('<div class="warn" id="missing"><b>Incomplete bag</b><ul>' + ''.join(
            f'<li>{item}</li>' for item in items) + '</ul></div>')
    if report.notes:
        body.append('<div class="warn" id="notes"><b>Notes on the recording</b><ul>' + ''.join(
            f'<li>{html.escape(note)}</li>' for note in report.notes) + '</ul></div>')
    body.append('<h2>Numbers</h2>')
    body.append(_numbers_html(numbers) if numbers else
                '<p>no report.json (run scripts/evaluate.py DIR for the verdict)</p>')
    if numbers and numbers.get('torque_quality_per_joint'):
        body.append('<h2>Torque quality</h2><p>Per joint, from scripts/evaluate.py: the applied '
                    'torque against the actuator model at the joint speed and bus recorded '
                    'with it, and the landing\'s chatter (torque_quality.py, '
                    'config/evaluation.yaml).</p>' + torque_table_html(numbers))
    sections = (
        ('keyframes.png', 'Take-off to landing', 'Renders of the recorded states, side view '
         '(x to the right), the camera follows the base. Orange: left leg, teal: right leg, '
         'light: arms, blue: torso. Checker squares are 0.25 m.'),
        ('landing.png', 'After touchdown',
         f'The same camera over the {LANDING_STRIP_S:.1f} s after touchdown.'),
        ('torque.png', 'Torque against the actuator limit (Fig. 9)', 'Applied torque '
         '(/actuator_state) and the interval the sim clipped it to: the actuator model at the '
         'joint speed and bus voltage its physics step started with.'),
        ('tracking_joints.png', 'Take-off tracking: leg joints (Fig. 8)',
         'WBIC q_des (where tracked: mode TRACK, kp &gt; 0) against the measured angles.'),
        ('tracking_centroidal.png', 'Take-off tracking: CoM and angular momentum (Fig. 8)',
         'Plan knots against the CoM and centroidal angular momentum computed with Pinocchio '
         'from /robot_state.'),
        ('timeline.png', 'Timeline', 'Phases and causes, bus voltage, battery power, contact '
         'normal forces: measured (touch sensors) against the landing MPC (first step) and '
         'the take-off plan.'),
    )
    body.append('<h2>Lift-off: the momentum the take-off left with</h2>'
                + _liftoff_html(report.liftoff))
    body.append('<h2>Touchdown: angular momentum about the feet</h2>'
                + _touchdown_html(report.touchdown))
    for name, heading, text in sections:
        body.append(f'<h2>{html.escape(heading)}</h2><p>{text}</p>')
        if name in report.files:
            body.append(f'<img src="{name}" alt="{name}">')
        else:
            why = report.skipped.get(name, 'not made')
            body.append(f'<p class="bad">{html.escape(name)}: {html.escape(why)}</p>')
    body.append('<h2>Video (real time)</h2>')
    video = next((report.files[n] for n in ('run.mp4', 'run.gif') if n in report.files), None)
    if video is None:
        body.append(f'<p class="bad">no video: '
                    f'{html.escape(report.skipped.get("run.mp4", "not made"))}</p>')
    elif video.suffix == '.mp4':
        body.append(f'<video src="{video.name}" controls loop muted width="640"></video>'
                    f'<p><a href="{video.name}">{video.name}</a> (bar at the bottom: phases, '
                    'white mark: now)</p>')
    else:
        body.append(f'<img src="{video.name}" alt="video">')
    page = ('<!DOCTYPE html><html><head><meta charset="utf-8"><title>'
            f'{html.escape(title)} report</title><style>{_CSS}</style></head><body>'
            + '\n'.join(body) + '</body></html>\n')
    Path(path).write_text(page, encoding='utf-8')


# ------------------------------------------------------------------------------ Table III

@dataclass
class TableRow:
    """One motion of Table III: this machine's KD / AAKD figures and the paper's times."""

    motion: str
    kd: dict | None
    aakd: dict | None
    paper: tuple[float, float] | None

    @property
    def overhead_percent(self) -> float | None:
        """AAKD solve time over KD's, % (None without both)."""
        if not self.kd or not self.aakd or not self.kd['solve_time_s']:
            return None
        return 100.0 * (self.aakd['solve_time_s'] / self.kd['solve_time_s'] - 1.0)


def planner_table(records: list[dict]) -> list[TableRow]:
    """Rows of Table III from bench_planner records (repeats: median time, worst ratio)."""
    grouped: dict[tuple[str, str], list[dict]] = {}
    motions: list[str] = []
    for record in records:
        motion, mode = str(record['motion']), str(record['mode']).lower()
        grouped.setdefault((motion, mode), []).append(record)
        if motion not in motions:
            motions.append(motion)

    def merge(group: list[dict] | None) -> dict | None:
        if not group:
            return None
        return {'solve_time_s': float(np.median([r['solve_time_s'] for r in group])),
                'iterations': int(np.median([r.get('iterations', 0) for r in group])),
                'max_torque_ratio': float(max(r.get('max_torque_ratio', float('nan'))
                                              for r in group)),
                'success': all(bool(r.get('success')) for r in group), 'count': len(group)}
    return [TableRow(m, merge(grouped.get((m, 'kd'))), merge(grouped.get((m, 'aakd'))),
                     PAPER_TABLE_III.get(m)) for m in motions]


_TABLE_HEAD = ('motion', 'KD s', 'AAKD s', 'AAKD overhead %', 'KD iter', 'AAKD iter',
               'KD max τ/limit', 'AAKD max τ/limit', 'paper KD s', 'paper AAKD s',
               'paper overhead %')


def _table_cells(row: TableRow) -> list[str]:
    def cell(entry, key, fmt):
        if entry is None:
            return '-'
        text = format(entry[key], fmt)
        return text if entry['success'] else text + ' (failed)'
    overhead = row.overhead_percent
    return [row.motion, cell(row.kd, 'solve_time_s', '.2f'), cell(row.aakd, 'solve_time_s', '.2f'),
            f'{overhead:+.0f}' if overhead is not None else '-',
            cell(row.kd, 'iterations', 'd'), cell(row.aakd, 'iterations', 'd'),
            cell(row.kd, 'max_torque_ratio', '.2f'), cell(row.aakd, 'max_torque_ratio', '.2f'),
            f'{row.paper[0]:.2f}' if row.paper else '-', f'{row.paper[1]:.2f}' if row.paper
            else '-', f'{100.0 * (row.paper[1] / row.paper[0] - 1.0):+.0f}' if row.paper else '-']


_TABLE_NOTE = ('Solve time: IPOPT wall time of one solve of the compiled problem '
               '(scripts/dev/bench_planner.py). max τ/limit: worst |τ| / actuator limit over knots '
               'and joints by the exact check (> 1: the plan asks for more than the actuators '
               'give). Paper: Table III. Times depend on the machine.')


def planner_table_markdown(rows: list[TableRow]) -> str:
    """Table III as markdown."""
    lines = ['# Planner benchmark (Table III)', '',
             '| ' + ' | '.join(_TABLE_HEAD) + ' |', '|' + '---|' * len(_TABLE_HEAD)]
    lines += ['| ' + ' | '.join(_table_cells(row)) + ' |' for row in rows]
    return '\n'.join(lines + ['', _TABLE_NOTE, ''])


def planner_table_html(rows: list[TableRow]) -> str:
    """Table III as a stand-alone HTML page."""
    head = ''.join(f'<th>{html.escape(h)}</th>' for h in _TABLE_HEAD)
    body = ''.join('<tr>' + ''.join(f'<td>{html.escape(c)}</td>' for c in _table_cells(row))
                   + '</tr>' for row in rows)
    return ('<!DOCTYPE html><html><head><meta charset="utf-8"><title>Table III</title>'
            f'<style>{_CSS}</style></head><body><h1>Planner benchmark (Table III)</h1>'
            f'<table><tr>{head}</tr>{body}</table><p>{html.escape(_TABLE_NOTE)}</p>'
            '</body></html>\n')


def write_planner_table(json_path, out_dir) -> dict[str, Path]:
    """Read bench_planner's JSON records and write table.md and table.html into out_dir.

    :raises ValueError: when the file is not a list of benchmark records.
    """
    try:
        with open(json_path, encoding='utf-8') as stream:
            records = json.load(stream)
    except (OSError, ValueError) as error:
        raise ValueError(f'{json_path}: cannot read benchmark records: {error}') from None
    if isinstance(records, dict) and 'records' in records:
        records = records['records']
    if not isinstance(records, list) or not all(
            isinstance(r, dict) and {'motion', 'mode', 'solve_time_s'} <= set(r)
            for r in records):
        raise ValueError(f'{json_path}: expected a list of records with motion, mode, '
                         'solve_time_s (scripts/dev/bench_planner.py --json)')
    rows = planner_table(records)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    (out / 'table.md').write_text(planner_table_markdown(rows), encoding='utf-8')
    (out / 'table.html').write_text(planner_table_html(rows), encoding='utf-8')
    return {'table.md': out / 'table.md', 'table.html': out / 'table.html'}


__all__ = ['BagError', 'CentroidalTracking', 'ForceCurves', 'JointTracking', 'OUTPUT_NEEDS',
           'PAPER_TABLE_III', 'REPORT_TOPICS', 'Report', 'RunData', 'RunRenderer',
           'StateArrays', 'TorqueCurves', 'build_render_model', 'centroidal_momentum',
           'centroidal_tracking', 'force_curves', 'iter_renders', 'joint_tracking', 'load_run',
           'planner_table', 'render_states', 'state_arrays', 'torque_curves', 'write_index',
           'write_planner_table', 'write_report', 'write_video']
