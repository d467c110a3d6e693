"""The per-phase WBIC controller, ROS-free: one RobotState in, one joint command out.

* STAND: body upright, its yaw from the phase entry's turned (at stand.yaw_rate) to the feet's
  heading while both feet are down, so the robot stands square over its feet (a landing that
  twisted the body over planted feet leaves the hip yaws at zero again); CoM over the centre of
  the contacts in stance at the nominal stand height (+ stand.com_height, rate-limited), joint
  posture 'stand'; f_ref = the weight split evenly over the stance contacts.
* TAKEOFF: the plan at the phase time: body orientation and angular velocity, centroidal
  angular momentum, CoM position / velocity / acceleration, joints, f_ref = planned forces.
  Stance contacts = sensor closed and planned in contact.
* FLIGHT: joint PD along the plan's flight joint trajectory (no contact, no QP), with the
  flight corrections the plan carries (PlanData.flight_corrections, from the motion library):
  turn_sync, followed by the angle turned; touchdown_timing, run ahead by the capture point
  predicted for the impact (touchdown_timing.py); landing_hip_offset, the hip pitches offset by
  it, to bring the feet under the CoM (their gains: flight.* of config/wbic.yaml);
  tau_ff = the free-floating inverse dynamics of the plan's joint accelerations (times
  flight.feedforward_share).
* LANDING: f_ref = first step's forces of the latest MPC solution; body orientation, ω and CoM
  from the MPC's predicted state at the solution's age; centroidal momentum I_G ω_MPC; posture
  = the plan's landing posture. For the first mpc_grace_s of landing with no solution yet:
  weight-split forces and the touchdown orientation (upright, yaw kept).
* FALLEN / DAMPING, and every failure: MODE_DAMPING with the reason (never an exception):
  non-finite state, stale state (> stale_state_s), no plan in TAKEOFF, no MPC solution in
  LANDING after the grace, a QP or linear-algebra failure.
Commanded positions are clipped to the URDF joint ranges.
"""
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from humanoid_description import phases as pm
from humanoid_description.joints import (CONTACT_NAMES, NUM_CONTACTS, NUM_JOINTS, SIDES,
                                         joint_index)
from humanoid_description.model import GRAVITY
from humanoid_description.poses import pose_joint_positions, stand_com_height
from humanoid_description.stance import feet_heading
from humanoid_wbic.force_qp import QpError
from humanoid_wbic.references import (LANDING_HIP_OFFSET, TOUCHDOWN_TIMING, TURN_SYNC,
                                      euler_zyx_to_matrix, flight_turn, quat_xyzw_to_matrix)
from humanoid_wbic.robot_dynamics import RobotDynamics, state_from_world_twist
from humanoid_wbic.task_body_orientation import BodyOrientationTask
from humanoid_wbic.task_centroidal import CentroidalMomentumTask
from humanoid_wbic.task_com import ComPositionTask
from humanoid_wbic.task_foot import FramePositionTask
from humanoid_wbic.task_posture import JointPostureTask
from humanoid_wbic.touchdown_timing import (LandingHipOffset, TouchdownTiming, flight_geometry,
                                            hip_offset_sign, predict_touchdown)
from humanoid_wbic.wbic import TorqueLimits, WbicSolver

# s: a phase start this close to a state's stamp counts as reached (sim times are sums of
# 2 ms ticks; the take-off's start is the manager's now + a lead).
PHASE_START_TOLERANCE_S = 1e-6

MODE_TRACK, MODE_DAMPING = 0, 1      # JointCommand constants


@dataclass
class StateData:
    """One RobotState as arrays (world frame)."""

    stamp: float
    base_position: np.ndarray
    base_quat: np.ndarray          # xyzw
    base_linear_velocity: np.ndarray
    base_angular_velocity: np.ndarray
    joint_position: np.ndarray
    joint_velocity: np.ndarray
    foot_contact: tuple


@dataclass
class FlightSync:
    """The turn followed in flight: the angle turned since lift-off (rad, about the plan's
    axis) at sim time stamp (s), and the latest plan time followed (s)."""

    angle: float
    stamp: float
    plan_time: float
    time_rate: float = 1.0   # d(plan time)/d(sim time) now: the joint rates' scale


@dataclass
class Command:
    mode: int
    q_des: np.ndarray
    qd_des: np.ndarray
    tau_ff: np.ndarray
    kp: np.ndarray
    kd: np.ndarray
    source: str
    reason: str = ''


def _yaw_only(rotation):
    return pin.rpy.rpyToMatrix(0.0, 0.0, _yaw_of(rotation))


def _yaw_of(rotation):
    return float(np.arctan2(rotation[1, 0], rotation[0, 0]))


def _wrap(angle):
    return float((angle + np.pi) % (2.0 * np.pi) - np.pi)


class WbicController:
    """Holds the model, the solver, the tasks and the latest references.

    model: Pinocchio model (with armature). config: config.ControllerConfig.
    """

    def __init__(self, model, config, actuators=None):
        """actuators: humanoid_actuators.ActuatorModel for the QP's torque rows (None: none)."""
        self.model = model
        self.actuators = actuators
        self._bus = None               # (V, sim time) of the latest bus voltage reading
        self.dyn = RobotDynamics(model)
        self.lower = model.lowerPositionLimit[7:].copy()
        self.upper = model.upperPositionLimit[7:].copy()
        self.stand_joints = pose_joint_positions('stand')
        self._hip_pitch = [joint_index(f'{side}_hip_pitch') for side in SIDES]
        self._hip_abad = [joint_index(f'{side}_hip_abad') for side in SIDES]
        # Looked up once: the flight's foot placement needs the hips' positions every tick.
        self._hip_pitch_joint_ids = [model.getJointId(f'{side}_hip_pitch') for side in SIDES]
        # The contact points of each leg, in SIDES order (left toe, heel; right toe, heel).
        self._leg_contacts = [[i for i, name in enumerate(CONTACT_NAMES) if name.startswith(side)]
                              for side in SIDES]
        # The right ab/ad axis is the left's negated (the URDF mirrors it).
        self._abad_sign = np.array([1.0, -1.0])
        self._nominal_com_height = stand_com_height(model)
        self.plan = None
        self._flight_turn = None       # the plan's FlightTurn (None: no turn to follow)
        self._flight_sync = None       # FlightSync of the present flight
        self._flight_geometry = None   # the plan's touchdown_timing.FlightGeometry (or None)
        self._touchdown_timing = None  # TouchdownTiming of the present flight (or None)
        self._hip_offset = None        # LandingHipOffset of the present flight (or None)
        self._flight_time_rate = 1.0   # d(plan time)/dt of the latest flight tick
        self.mpc = None
        self.phase_motion = ''
        self.last_result = None
        self.phase = pm.STAND
        self.phase_start = 0.0
        self._phase_entry = None       # (yaw rotation, support centre) at the phase entry
        self._com_height_ref = None
        self._posture_ref = None
        self._stand_yaw_ref = None     # rad, the stand's heading reference (rate-limited)
        self._last_time = None
        self._last_closed = {}         # contact -> last sim time its sensor was closed
        self._pending_phase = None     # (phase, start, motion) announced ahead of its start
        self._last_now = None          # sim time of the latest state computed
        self.configure(config)

    def configure(self, config):
        """New parameters (already checked by config.controller_config)."""
        self.config = config
        if not all(ref is None or np.isfinite(ref).all()
                   for ref in (self._com_height_ref, self._posture_ref, self._stand_yaw_ref)):
            self.restart_references()
        self.solver = WbicSolver(config.settings)
        dyn = self.dyn
        self.tasks = {
            'body_orientation': BodyOrientationTask(dyn),
            'centroidal_momentum': CentroidalMomentumTask(),
            'com_position': ComPositionTask(),
            'joint_posture': JointPostureTask(dyn.nv),
        }
        self.foot_tasks = [FramePositionTask(dyn, name) for name in dyn.contact_frames]

    def restart_references(self):
        """Drop the rate-limited stand references and the phase entry (a sim reset, or a
        reference made non-finite): the next tick starts them again from the state."""
        self._com_height_ref = None
        self._posture_ref = None
        self._stand_yaw_ref = None
        self._phase_entry = None
        self._last_time = None
        self._last_closed = {}

    # ----- inputs -----
    def set_phase(self, phase, start_time, motion=''):
        """The phase manager's phase, its start (s of sim time) and the motion executed.

        A phase announced ahead of its start (the take-off, published takeoff_lead_s early so
        that it is here in time) is entered at the first state at or after its start: until
        then the controller goes on as before. So the tick on which the message happens to
        arrive does not change what the robot does (in the graph it arrives 1-2 ticks after
        the state that caused it, and each tick earlier in the take-off's first-knot hold
        changed the back flip's momentum at lift-off by ~0.2 kg m^2/s).
        """
        if self._last_now is not None and start_time > self._last_now + PHASE_START_TOLERANCE_S:
            self._pending_phase = (int(phase), float(start_time), motion)
            return
        self._pending_phase = None
        self._enter_phase(phase, start_time, motion)

    def _enter_phase(self, phase, start_time, motion):
        self.phase_motion = motion
        if phase != self.phase or start_time != self.phase_start:
            self.phase, self.phase_start = int(phase), float(start_time)
            self._phase_entry = None
            self._last_closed = {}
            self._posture_ref = None
            self._stand_yaw_ref = None
            self._last_time = None     # the rate limits' dt restarts with the phase
            self._flight_sync = None
            self._touchdown_timing = None
            self._hip_offset = None

    def set_plan(self, plan):
        self.plan = plan
        self._flight_turn = None if plan is None else flight_turn(plan)
        predicted = plan is not None and any(
            name in plan.flight_corrections for name in (TOUCHDOWN_TIMING, LANDING_HIP_OFFSET))
        self._flight_geometry = (flight_geometry(plan, self._flight_turn) if predicted
                                 else None)

    def set_bus_voltage(self, volts, stamp):
        """The measured bus voltage (V) at sim time stamp (s), for the torque rows."""
        if np.isfinite(volts) and volts > 0.0 and np.isfinite(stamp):
            self._bus = (float(volts), float(stamp))

    def torque_limits(self, gains, now):
        """The QP's TorqueLimits at the present joint speeds (dyn updated), or None.

        The actuators' interval at the latest bus voltage (the configured one if none is
        fresher than stale_state_s), shrunk about its centre to torque_limit_share.
        """
        cfg = self.config
        if self.actuators is None or cfg.torque_limit_share <= 0.0:
            return None
        bus = cfg.torque_limit_bus_voltage
        if self._bus is not None and now - self._bus[1] <= cfg.stale_state_s:
            bus = self._bus[0]
        lower, upper = self.actuators.torque_limits(self.dyn.joint_velocities, bus)
        centre, half = 0.5 * (upper + lower), 0.5 * (upper - lower)
        share = cfg.torque_limit_share
        return TorqueLimits(centre - share * half, centre + share * half, gains.joint_kp,
                            gains.joint_kd, cfg.max_delta_q, cfg.torque_relaxation_weight)

    def set_mpc(self, mpc):
        self.mpc = mpc if mpc.success else self.mpc

    # ----- output -----
    def damping(self, reason, state=None):
        q = (np.clip(state.joint_position, self.lower, self.upper) if state is not None
             and np.isfinite(state.joint_position).all() else self.stand_joints.copy())
        zeros = np.zeros(NUM_JOINTS)
        return Command(MODE_DAMPING, q, zeros, zeros.copy(), zeros.copy(),
                       self.config.damping_kd.copy(), f'wbic/DAMPING: {reason}', reason)

    def compute(self, state, now):
        """The command for one state at sim time now. Never raises."""
        pending = self._pending_phase
        if pending is not None and now >= pending[1] - PHASE_START_TOLERANCE_S:
            self._pending_phase = None
            self._enter_phase(*pending)
        self._last_now = now
        try:
            return self._compute(state, now)
        except (ValueError, QpError, np.linalg.LinAlgError, RuntimeError) as error:
            kind = 'QP failure' if isinstance(error, QpError) else 'WBIC failure'
            return self.damping(f'{kind}: {error}', state)

    def _compute(self, state, now):
        cfg = self.config
        try:
            q, v = state_from_world_twist(state.base_position, state.base_quat,
                                          state.base_linear_velocity,
                                          state.base_angular_velocity, state.joint_position,
                                          state.joint_velocity)
        except ValueError as error:
            return self.damping(f'bad robot state: {error}', state)
        age = now - state.stamp
        if age > cfg.stale_state_s:
            return self.damping(f'stale robot state: {1e3 * age:.1f} ms old', state)
        phase = self.phase
        if phase in (pm.FALLEN, pm.DAMPING):
            return self.damping(f'phase {pm.PHASE_NAMES[phase]}', state)
        if phase == pm.FLIGHT:
            return self._flight(state, q, v, now)
        self.dyn.update(q, v)
        contacts = tuple(i for i in range(NUM_CONTACTS) if state.foot_contact[i])
        if phase == pm.STAND:
            return self._stand(state, contacts, now)
        if phase == pm.TAKEOFF:
            return self._takeoff(state, contacts, now)
        return self._landing(state, contacts, now)

    def _flight(self, state, q, v, now):
        """Joint PD along the plan's flight joint trajectory, ending in its landing posture.

        The plan's time is re-based on the actual lift-off (the start of this phase), so the
        legs reach the landing posture at the planned time after lift-off. The feet are kept
        where the plan puts them relative to the CoM in the WORLD, not the torso: with the
        plan's joint angles at the present base pose, each foot's horizontal offset from the
        CoM is compared with the plan's, and the difference is taken out at the hip (pitch for
        x, ab/ad for y, by offset / hip-to-foot length). This covers a torso pitched or rolled
        at lift-off (its CoM leans ahead of the hips) as well as arms off their plan.
        """
        cfg = self.config
        zeros = np.zeros(NUM_JOINTS)
        if self.plan is None:
            return Command(MODE_TRACK, np.clip(self.stand_joints, self.lower, self.upper),
                           zeros, zeros.copy(), cfg.flight_kp.copy(), cfg.flight_kd.copy(),
                           'wbic/FLIGHT (no plan: stand posture)')
        plan_time = self.flight_plan_time(state, now, q, v)
        sample = self.plan.sample(plan_time)
        # d(plan time)/dt: the targets' rates are the plan's times it (1 by the clock).
        time_rate = self._flight_time_rate
        target = sample.joint_position.copy()
        velocity = time_rate * sample.joint_velocity
        target += self._foot_placement_correction(q, sample)
        target[self._hip_pitch] += self._landing_hip_offset(state, now, plan_time, q, v)
        # Ab/ad < 0 brings a foot toward the other on both sides (mirrored axes): the legs
        # must not cross (neither the plan nor this correction knows about self-collision).
        target[self._hip_abad] = np.maximum(target[self._hip_abad], -cfg.flight_max_hip_adduction)
        # The plan's joint accelerations as torques (the base unactuated): with the joint PD
        # alone a flip's knees lagged their extension by 0.2 rad (kp 60: the 12 N m the swing
        # needs), and its feet touched down 7 cm nearer the CoM than the plan's.
        tau_ff = cfg.flight_feedforward_share * self.dyn.free_flight_torques(
            q, v, time_rate ** 2 * sample.joint_acceleration)
        return Command(MODE_TRACK, np.clip(target, self.lower, self.upper), velocity, tau_ff,
                       cfg.flight_kp.copy(), cfg.flight_kd.copy(), 'wbic/FLIGHT')

    def flight_plan_time(self, state, now, q=None, v=None):
        """The plan time to follow in flight: the turn's (flight_turn_time), run ahead by the
        touchdown timing's advance when the plan has it; sets d(plan time)/dt for _flight. q, v:
        the state's Pinocchio configuration and velocity when the caller has them."""
        plan_time = self.flight_turn_time(state, now)
        turn_rate = 1.0 if self._flight_sync is None else self._flight_sync.time_rate
        advance, advance_rate = self._touchdown_advance(state, now, plan_time, q, v)
        self._flight_time_rate = turn_rate + advance_rate
        return plan_time + advance

    def _touchdown_advance(self, state, now, plan_time, q, v):
        """(advance s, its rate) of touchdown_timing for this flight; (0, 0) when it is off."""
        if not self._predicts_for(TOUCHDOWN_TIMING):
            return 0.0, 0.0
        if self._touchdown_timing is None:
            self._touchdown_timing = TouchdownTiming(self.config.touchdown_timing)
        return self._step_decision(self._touchdown_timing, state, now, plan_time, q, v)

    def _landing_hip_offset(self, state, now, plan_time, q, v):
        """The hips' pitch offset (rad) of landing_hip_offset for this flight; 0 when off."""
        if not self._predicts_for(LANDING_HIP_OFFSET):
            return 0.0
        if self._hip_offset is None:
            self._hip_offset = LandingHipOffset(self.config.landing_hip_offset,
                                                hip_offset_sign(self._flight_geometry))
        return self._step_decision(self._hip_offset, state, now, plan_time, q, v)[0]

    def _step_decision(self, decision, state, now, plan_time, q, v):
        """One tick of a flight decision (touchdown_timing's _RampedDecision): the predicted
        capture point while its window is open, then (value, rate)."""
        time_in_flight = now - self.phase_start
        along_turn = (self._predicted_along_turn(state, plan_time, q, v)
                      if decision.wants_prediction(time_in_flight) else None)
        return decision.update(now, time_in_flight, along_turn)

    def _predicts_for(self, correction):
        """Whether this flight is the plan's motion, the plan carries the flight correction
        and the plan's geometry is there."""
        return (self._flight_geometry is not None and self.plan is not None
                and self.phase_motion == self.plan.motion
                and correction in self.plan.flight_corrections)

    def _predicted_along_turn(self, state, plan_time, q, v):
        """The impact's capture point along the turn (m) predicted from the state, or None."""
        if q is None or v is None:
            q, v = state_from_world_twist(state.base_position, state.base_quat,
                                          state.base_linear_velocity,
                                          state.base_angular_velocity,
                                          state.joint_position, state.joint_velocity)
        com, com_velocity, momentum = self.dyn.free_flight_momentum(q, v)
        geometry = self._flight_geometry
        prediction = predict_touchdown(
            geometry, plan_time, com, com_velocity, momentum, state.base_quat,
            self.dyn.mass, GRAVITY, self.config.touchdown_timing.body_turn_share)
        return None if prediction is None else prediction.along_turn(geometry.turn_axis)

    def flight_turn_time(self, state, now):
        """The plan time by the turn: the clock's, or with turn_sync the turn's.

        By the clock, the plan time is the plan's lift-off plus the time since the actual
        lift-off. When the plan carries turn_sync (the full turns), it is the time
        at which the plan has turned as far as the body has (its rate about the plan's axis,
        integrated from the lift-off attitude's error), within flight.turn_sync_window_s of
        the clock's and never going back; its rate, d(plan time)/dt, scales the joint rates and
        accelerations sent (_flight). The tuck then opens when the turn is done, not at a
        fixed time: a body turning faster than planned opens early, and the larger inertia of
        the open posture slows the turn; one turning slower stays tucked longer and catches up
        (the turn is fixed by the take-off's momentum: the posture is all flight can change).
        """
        cfg = self.config
        clock_time = self.plan.liftoff_time + (now - self.phase_start)
        turn = self._flight_turn
        window = cfg.flight_turn_sync_window_s
        if window <= 0.0 or turn is None or TURN_SYNC not in self.plan.flight_corrections:
            return clock_time
        if self._flight_sync is None:
            planned = self.plan.sample(self.plan.liftoff_time).rotation
            measured = quat_xyzw_to_matrix(state.base_quat)
            error = pin.log3(measured @ planned.T)      # world axes
            self._flight_sync = FlightSync(float(error @ turn.axis), now, clock_time)
        sync = self._flight_sync
        body_rate = float(np.asarray(state.base_angular_velocity) @ turn.axis)
        sync.angle += max(now - sync.stamp, 0.0) * body_rate
        sync.stamp = now
        turned = turn.time_at(sync.angle)
        plan_time = float(np.clip(turned, clock_time - window, clock_time + window))
        planned_rate = turn.rate_at(turned)
        if plan_time < sync.plan_time:
            sync.time_rate = 0.0          # held: never back
        elif plan_time != turned or planned_rate <= 1e-6:
            sync.time_rate = 1.0          # at the window's edge, which moves with the clock
        else:
            # (Twice the plan's rate leaves the window within a few ticks: the bound only
            # keeps a noisy rate from commanding a burst.)
            sync.time_rate = float(np.clip(body_rate / planned_rate, 0.0, 2.0))
        sync.plan_time = max(plan_time, sync.plan_time)
        return sync.plan_time

    def _foot_placement_correction(self, q, sample):
        """Hip pitch / ab/ad changes (NUM_JOINTS,) that put the feet where the plan has them
        relative to the CoM, at the present base pose (see _flight)."""
        q_plan = np.asarray(q, dtype=float).copy()
        q_plan[7:] = sample.joint_position
        com, feet, hips = self.dyn.placement_at(q_plan, self._hip_pitch_joint_ids)
        planned = sample.contact_position - sample.com_position
        rotation = quat_xyzw_to_matrix(np.asarray(q[3:7], dtype=float))
        heading = _yaw_only(rotation)
        limit = self.config.flight_foot_placement_hip_limit
        correction = np.zeros(NUM_JOINTS)
        for leg, points in enumerate(self._leg_contacts):
            error_world = (com + planned[points].mean(axis=0)) - feet[points].mean(axis=0)
            error = heading.T @ error_world
            length = max(np.linalg.norm(hips[leg] - feet[points].mean(axis=0)), 0.1)
            # Hip pitch < 0 swings the foot forward; ab/ad > 0 moves it outward (mirrored).
            correction[self._hip_pitch[leg]] = np.clip(-error[0] / length, -limit, limit)
            correction[self._hip_abad[leg]] = np.clip(
                self._abad_sign[leg] * error[1] / length, -limit, limit)
        return correction

    def _entry(self, contacts):
        if self._phase_entry is None:
            points = self.dyn.contact_positions()
            used = list(contacts) or list(range(NUM_CONTACTS))
            centre = points[used].mean(axis=0)
            self._phase_entry = (_yaw_only(self.dyn.base_rotation), centre,
                                 float(points[:, 2].min()))
        return self._phase_entry

    def _weight_split(self, contacts):
        force = np.zeros((len(contacts), 3))
        if contacts:
            force[:, 2] = self.dyn.mass * GRAVITY / len(contacts)
        return force

    def _stand(self, state, contacts, now):
        cfg, dyn = self.config, self.dyn
        # A foot with a point down stands flat: both its points count. On the stiff floor a
        # foot set down after a push read its toe at 2-4 N (under the 5 N sensor threshold),
        # the CoM target below moved over the other three points, and the toe stayed off.
        down = set(contacts)
        contacts = tuple(point for points in self._leg_contacts if down.intersection(points)
                         for point in points)
        yaw_rotation, _, ground = self._entry(contacts)
        # The centre of the points in contact: a foot lifted by a push leaves the CoM target
        # over the other one.
        points = dyn.contact_positions()
        centre = points[list(contacts)].mean(axis=0) if contacts else dyn.com
        target_height = ground + self._nominal_com_height + cfg.stand_com_height
        dt = 0.0 if self._last_time is None else max(0.0, now - self._last_time)
        self._last_time = now
        if self._com_height_ref is None or not np.isfinite(self._com_height_ref):
            self._com_height_ref = float(dyn.com[2])
        step = cfg.stand_com_height_rate * dt
        delta = np.clip(target_height - self._com_height_ref, -step, step)
        self._com_height_ref += float(delta)
        velocity = np.array([0.0, 0.0, delta / dt if dt > 0.0 else 0.0])
        com = np.array([centre[0] + cfg.stand_com_offset_x, centre[1], self._com_height_ref])
        # Square over the feet: with both feet down the heading goes to theirs; with a foot
        # lifted (a push) it is held.
        if self._stand_yaw_ref is None or not np.isfinite(self._stand_yaw_ref):
            self._stand_yaw_ref = _yaw_of(yaw_rotation)
        yaw_step = 0.0
        if len(contacts) == NUM_CONTACTS:
            heading = feet_heading(points)
            yaw_step = float(np.clip(_wrap(heading - self._stand_yaw_ref),
                                     -cfg.stand_yaw_rate * dt, cfg.stand_yaw_rate * dt))
            self._stand_yaw_ref = _wrap(self._stand_yaw_ref + yaw_step)
        if self._posture_ref is None:
            self._posture_ref = np.clip(dyn.joint_positions, self.lower, self.upper)
        posture_step = np.clip(self.stand_joints - self._posture_ref,
                               -cfg.stand_posture_rate * dt, cfg.stand_posture_rate * dt)
        self._posture_ref = self._posture_ref + posture_step
        posture_velocity = posture_step / dt if dt > 0.0 else np.zeros(NUM_JOINTS)
        omega = np.array([0.0, 0.0, yaw_step / dt if dt > 0.0 else 0.0])
        refs = dict(rotation=pin.rpy.rpyToMatrix(0.0, 0.0, self._stand_yaw_ref), omega=omega,
                    h=np.zeros(3), com=com, com_vel=velocity, com_acc=np.zeros(3),
                    joints=self._posture_ref, joint_vel=posture_velocity)
        return self._wbic('stand', state, contacts, refs, self._weight_split(contacts), now)

    def _takeoff(self, state, contacts, now):
        self._com_height_ref = None
        self._posture_ref = None
        if self.plan is None:
            return self.damping('no plan in TAKEOFF', state)
        if self.phase_motion and self.plan.motion != self.phase_motion:
            return self.damping(f'TAKEOFF of {self.phase_motion!r} but the plan is for '
                                f'{self.plan.motion!r}', state)
        plan_time = now - self.phase_start
        sample = self.plan.sample(plan_time)
        # The plan's contact schedule, not the sensors: in the crouch the plan unloads the feet
        # to a few newtons, below the touch sensors' threshold, while they are still down. In
        # the last push a point whose sensor opened has left the ground (takeoff_release_s).
        releasing = plan_time >= self.plan.liftoff_time - self.config.takeoff_release_s
        active = tuple(i for i in range(NUM_CONTACTS) if sample.in_contact[i]
                       and (i in contacts or not releasing))
        refs = dict(rotation=sample.rotation, omega=sample.angular_velocity,
                    omega_dot=sample.angular_acceleration,
                    h=sample.angular_momentum, com=sample.com_position,
                    com_vel=sample.com_velocity, com_acc=sample.com_acceleration,
                    joints=sample.joint_position, joint_vel=sample.joint_velocity,
                    joint_acc=sample.joint_acceleration,
                    swing={i: sample.contact_position[i] for i in range(NUM_CONTACTS)
                           if i not in active})
        f_ref = sample.contact_force[list(active)] if active else np.zeros((0, 3))
        return self._wbic('takeoff', state, active, refs, f_ref, now)

    def _landing(self, state, contacts, now):
        cfg, dyn = self.config, self.dyn
        self._com_height_ref = None
        self._posture_ref = None
        yaw_rotation, centre, ground = self._entry(contacts)
        posture = (self.plan.landing_joint_position if self.plan is not None
                   else self.stand_joints)
        mpc = self.mpc
        age = None if mpc is None else now - mpc.stamp
        fresh = mpc is not None and -cfg.stale_state_s <= age <= cfg.mpc_max_age_s
        if fresh and mpc.stamp >= self.phase_start - cfg.stale_state_s:
            x = mpc.predicted(max(age, 0.0))
            refs = dict(rotation=euler_zyx_to_matrix(x[0:3]), omega=x[6:9],
                        h=dyn.centroidal_inertia @ x[6:9], com=x[3:6], com_vel=x[9:12],
                        com_acc=np.zeros(3), joints=posture, joint_vel=np.zeros(NUM_JOINTS))
            step = min(int(max(age, 0.0) / mpc.dt), mpc.contact_force.shape[0] - 1)
            # The MPC's contact set (the paper lands on full contact: all four points) for the
            # points down now or a moment ago: a heel that rebounds for a few ms is still held
            # flat. A point that is not down (one foot first, after a roll error) is not held
            # in the air as if in contact: it is driven down to the ground.
            for index in contacts:
                self._last_closed[index] = now
            hold = cfg.landing_contact_hold_s
            active = tuple(i for i in range(NUM_CONTACTS) if mpc.contact_mask[i]
                           and now - self._last_closed.get(i, -np.inf) <= hold)
            refs['swing'] = self._touchdown_targets(active, ground)
            # The step of the latest solution we are in now: its first step while the
            # solution is younger than one MPC dt (always, at 10 Hz with dt = 0.1 s).
            f_ref = mpc.contact_force[step][list(active)]
            return self._wbic('landing', state, active, refs, f_ref, now)
        if now - self.phase_start <= cfg.mpc_grace_s:
            com = np.array([centre[0], centre[1], dyn.com[2]])
            refs = dict(rotation=yaw_rotation, omega=np.zeros(3), h=np.zeros(3), com=com,
                        com_vel=np.zeros(3), com_acc=np.zeros(3), joints=posture,
                        joint_vel=np.zeros(NUM_JOINTS))
            # The weight split is only a guess at the impact forces: trust it as little as the
            # stand does, or its even heel/toe split tips a CoM landing over the toes.
            return self._wbic('landing', state, contacts, refs, self._weight_split(contacts),
                              now, note=' (no MPC solution yet: weight split)',
                              force_weight=cfg.phases['stand'].force_weight)
        return self.damping('LANDING with no MPC solution (last heard: none)' if mpc is None else
                            f'LANDING: MPC solution {age:.3f} s old (last heard: '
                            f'{mpc.stamp:.3f} s)', state)

    def _touchdown_targets(self, active, ground):
        """Contact points not yet down: where they are in x, y, on the ground in z."""
        points = self.dyn.contact_positions()
        targets = {}
        for index in range(NUM_CONTACTS):
            if index not in active:
                targets[index] = np.array([points[index, 0], points[index, 1], ground])
        return targets

    def _wbic(self, phase, state, contacts, refs, f_ref, now, note='', force_weight=None):
        cfg, dyn = self.config, self.dyn
        gains = cfg.phases[phase]
        force_weight = gains.force_weight if force_weight is None else force_weight
        tasks = []
        for name in gains.tasks:
            if name == 'foot_position':
                for index, target in refs.get('swing', {}).items():
                    task = self.foot_tasks[index]
                    task.set_gains(gains.task_kp[name], gains.task_kd[name])
                    task.set_reference(target)
                    tasks.append(task)
                continue
            task = self.tasks[name]
            task.set_gains(gains.task_kp.get(name), gains.task_kd[name])
            if name == 'body_orientation':
                task.set_reference(refs['rotation'], refs['omega'], refs.get('omega_dot'))
            elif name == 'centroidal_momentum':
                task.set_reference(refs['h'])
            elif name == 'com_position':
                task.set_reference(refs['com'], refs['com_vel'], refs['com_acc'])
            else:
                task.set_reference(refs['joints'], refs['joint_vel'], refs.get('joint_acc'))
            tasks.append(task)
        if not contacts:
            # No stance contact in a stance phase (e.g. bounced): joint PD on the posture, at
            # the reference's joint rates. A zero rate reference braked the take-off's hips
            # (15 rad/s at the end of a flip's push) by ~85 N m on each tick a rocking foot
            # left every sensor open, and the flip left short of its momentum.
            return Command(MODE_TRACK, np.clip(refs['joints'], self.lower, self.upper),
                           np.asarray(refs['joint_vel'], dtype=float).copy(),
                           np.zeros(NUM_JOINTS), cfg.flight_kp.copy(), cfg.flight_kd.copy(),
                           f'wbic/{phase.upper()}: no contact, joint PD')
        result = self.solver.solve(dyn, contacts, tasks, f_ref, force_weight,
                                   gains.floating_base_weight,
                                   self.torque_limits(gains, now))
        if not (np.isfinite(result.tau_ff).all() and np.isfinite(result.q_des).all()):
            return self.damping('WBIC produced a non-finite command', state)
        delta = np.clip(result.q_des - dyn.joint_positions, -cfg.max_delta_q, cfg.max_delta_q)
        q_des = np.clip(dyn.joint_positions + delta, self.lower, self.upper)
        self.last_result = result
        return Command(MODE_TRACK, q_des, result.qd_des, result.tau_ff, gains.joint_kp.copy(),
                       gains.joint_kd.copy(), f'wbic/{phase.upper()}{note}')
