"""The execution order of a goal, from its plan to TAKEOFF, ROS-free.

The phase manager node and scripts/dev/closed_loop.py step this one sequence; only how a plan
reaches its consumers differs (DDS and /plan_ack in the graph, a delayed call in one process).

    STAND_STILL ──the robot stood still stand_still_s──► the plan moved to where it stands,
                                                         PUBLISH ──► RECEIPT
        └──its feet stand off the moved plan's (needs_replan)──► REPLAN ──► REPLANNING
    REPLANNING ──the caller's plan from the measured stance (replanned)──► STAND_STILL
    RECEIPT ──every consumer holds the plan, the robot still──► TAKEOFF, takeoff_lead_s ahead

Refusals, each with its reason (phase_machine's outcomes):
* not standing still within stand_still_wait_s (a robot pushed, still landing): ABORTED;
* a start the plan cannot make (another surface; a box scene's start, fixed in the world): ABORTED;
* a consumer rejects the plan, or not every one holds it within plan_ack_wait_s of both sim
  and wall time: PLAN_FAILED (published again every plan_republish_s until then: a plan or an
  ack lost);
* the robot moved while the consumers took the plan: ABORTED.
The waits are on sim time with a wall-time bound each: a sim that stops stops its clock. The
plan-ack wait also lasts plan_ack_wait_s of wall time: DDS discovery and delivery run on the
wall clock, and a lock-step sim faster than real time can spend the wait's sim time before a
freshly started consumer has matched the plan's publisher.
"""
from dataclasses import dataclass, fields

import numpy as np

from humanoid_description import graph
from humanoid_description.phases import PHASE_NAMES, STAND, TERMINAL
from humanoid_description.robot_state import stamp_seconds
from humanoid_executive import plan_frame
from humanoid_executive.messages import phase_inputs_from_msg
from humanoid_executive.phase_machine import ABORTED, PLAN_FAILED

STAND_STILL_WALL_LIMIT_S = 120.0   # wall s: the stand-still wait's bound if sim time stops
PLAN_ACK_WALL_LIMIT_S = 30.0       # wall s: the plan-ack wait's bound if sim time stops

# Stages, and what a step asks of its caller.
STAND_STILL, REPLANNING, RECEIPT, DONE = 'STAND_STILL', 'REPLANNING', 'RECEIPT', 'DONE'
WAIT, PUBLISH, REPLAN, TAKEOFF, REFUSE = 'WAIT', 'PUBLISH', 'REPLAN', 'TAKEOFF', 'REFUSE'


@dataclass(frozen=True)
class SequenceTimes:
    """The sequence's times, s (config/phase_manager.yaml holds them and says why each)."""

    stand_still_s: float
    stand_still_wait_s: float
    plan_ack_wait_s: float
    plan_republish_s: float
    takeoff_lead_s: float

    @classmethod
    def from_values(cls, values):
        """From a mapping holding at least these names (the node's parameters)."""
        return cls(**{f.name: float(values[f.name]) for f in fields(cls)})


@dataclass(frozen=True)
class Step:
    """What the caller does now. WAIT: nothing. PUBLISH: give ``plan`` (the plan where the robot
    stands) to every consumer; ``reason`` says why when it is again. REPLAN: plan the motion
    again from RobotState ``state`` (``reason`` says why) and hand the result to
    TakeoffSequence.replanned. TAKEOFF: ``transition``, the machine's switch, is to be
    published. REFUSE: the goal ends with ``outcome``, ``reason``."""

    action: str
    plan: object = None
    transition: object = None
    outcome: str = ''
    reason: str = ''
    state: object = None


def stillness(state, surface_height, limits):
    """plan_frame.stillness_problem of a RobotState: '' if it stands still now."""
    inputs = phase_inputs_from_msg(state, 0.0, surface_height)
    o = state.base_pose.orientation
    return plan_frame.stillness_problem(inputs.contacts, inputs.linear_speed,
                                        inputs.angular_speed,
                                        plan_frame.quat_tilt(o.x, o.y, o.z, o.w), limits)


def start_limits(values):
    """plan_frame.StartLimits from the phase manager's parameters (a mapping)."""
    return plan_frame.StartLimits(
        linear_speed=values['settle_linear_speed'], angular_speed=values['settle_angular_speed'],
        tilt=values['start_tilt_limit_rad'], surface_tolerance=values['start_surface_tolerance_m'],
        fixed_distance=values['fixed_scene_distance_m'], fixed_yaw=values['fixed_scene_yaw_rad'])


def not_ready(machine, state, has_stood, surface_height, limits):
    """'' if a goal may start now, else why not (refused at once: a robot that moves is not held
    until it stops). A robot that has not yet stood still since the sim's start or reset (no
    state yet, or settling onto its feet) is not refused: the sequence waits for it."""
    if machine.phase != STAND:
        return f'the phase manager is in {PHASE_NAMES[machine.phase]} ({machine.cause})' + (
            '; reset first' if machine.phase in TERMINAL else '')
    if state is None or not has_stood:
        return ''
    problem = stillness(state, surface_height, limits)
    return f'the robot is not standing still: {problem}' if problem else ''


def contact_points(state, kinematics):
    """(4, 3) world contact points of RobotState ``state``, by the kinematics."""
    position, o = state.base_pose.position, state.base_pose.orientation
    return np.asarray(kinematics.contact_points((position.x, position.y, position.z),
                                                (o.x, o.y, o.z, o.w), state.joint_position))


def stance_offset(plan, state, kinematics):
    """m: the largest horizontal distance between a placed plan's knot-0 contact points and
    where RobotState ``state``'s are (by the kinematics): how far the robot's stance is from
    the one the plan pushes from."""
    points = contact_points(state, kinematics)
    planned = np.array([[p.x, p.y] for p in plan.knots[0].contact_position], dtype=float)
    return float(np.linalg.norm(planned - points[:, :2], axis=1).max())


def box_scene(plan):
    """Has the plan's scene a box fixed in the world (platform, table), so its frame stays?"""
    return plan.scene not in ('', 'flat')


def place_plan(plan, state, kinematics, limits):
    """(the plan moved to the robot's measured start pose, '') or (None, why not).

    The pose: the centre of the contact points and the feet's heading of RobotState ``state``
    (plan_frame.measured_pose). A scene with a box keeps the plan's frame (the box is the
    world's): the robot must stand at its start. The moved plan keeps the plan's stamp.
    """
    robot = plan_frame.measured_pose(contact_points(state, kinematics))
    start = plan_frame.plan_start_pose(plan)
    fixed = box_scene(plan)
    problem = plan_frame.start_problem(start, robot, fixed, limits)
    if problem:
        return None, f'cannot start here: {problem}'
    return plan_frame.transform_plan(plan, plan_frame.PlanarTransform.between(
        start, start if fixed else robot)), ''


class TakeoffSequence:
    """One goal's way from its plan (the planner's frame) to TAKEOFF; ``advance`` once per
    state or poll until it returns TAKEOFF or REFUSE.

    machine: the PhaseMachine (stepped by the caller on every state: its stillness is the
    stand-still wait's); place: (state) -> (the plan where the robot of RobotState ``state``
    stands, '') or (None, reason), called once the robot stood still (``place_plan``);
    needs_replan: None, or (placed plan, state) -> '' or why the plan should be made again
    from the measured stance (asked once per goal, before the plan is published).
    """

    def __init__(self, machine, motion, times, place, surface_height, limits,
                 needs_replan=None):
        self.machine = machine
        self.motion = motion
        self.times = times
        self._place = place
        self._needs_replan = needs_replan
        self._surface_height = surface_height
        self._limits = limits
        self.stage = STAND_STILL
        self.plan = None
        self._deadline = None
        self._wall_deadline = None
        self._published = None

    def advance(self, now, wall, state, receipt):
        """The next step at sim time ``now`` and wall time ``wall`` (s, monotonic).

        state: the latest RobotState (None: none yet). receipt: (plan) -> (held, refusal,
        waiting) of the consumers: every one holds the plan; one rejected it (why); the names
        of those that do not hold it yet. Called only once the plan is published.
        """
        if self.stage == STAND_STILL:
            return self._stand_still(now, wall, state)
        if self.stage == REPLANNING:
            return Step(WAIT)
        if self.stage == RECEIPT:
            return self._receipt(now, wall, state, receipt)
        raise RuntimeError(f'the sequence of {self.motion!r} has ended')

    def _stand_still(self, now, wall, state):
        times, machine = self.times, self.machine
        if self._deadline is None:
            self._deadline = now + times.stand_still_wait_s
            self._wall_deadline = wall + STAND_STILL_WALL_LIMIT_S
        if state is not None and machine.standing_still(stamp_seconds(state.header.stamp),
                                                        times.stand_still_s):
            plan, reason = self._place(state)
            if plan is None:
                return self._refuse(ABORTED, f'refused: {reason}')
            why = self._needs_replan(plan, state) if self._needs_replan is not None else ''
            if why:
                self._needs_replan = None    # once: the new plan starts where the robot is
                self.stage = REPLANNING
                return Step(REPLAN, reason=why, state=state)
            self.plan, self.stage = plan, RECEIPT
            self._published = now
            self._deadline = now + times.plan_ack_wait_s
            self._wall_minimum = wall + times.plan_ack_wait_s
            self._wall_deadline = wall + PLAN_ACK_WALL_LIMIT_S
            return Step(PUBLISH, plan=plan)
        if machine.phase != STAND or now > self._deadline or wall > self._wall_deadline:
            reason = (f'refused: the robot did not stand still for {times.stand_still_s:.1f} s '
                      f'within {times.stand_still_wait_s:.1f} s of sim time')
            present = self._not_ready(state)
            return self._refuse(ABORTED, reason + (f' ({present})' if present else ''))
        return Step(WAIT)

    def replanned(self, place):
        """The plan from the measured stance is here: ``place`` as the constructor's, for it.
        The robot must stand still again (it stood while the plan was made, so at once unless
        it moved), with the stand-still wait started afresh."""
        if self.stage != REPLANNING:
            raise RuntimeError(f'replanned in {self.stage}, not {REPLANNING}')
        self._place, self.stage = place, STAND_STILL
        self._deadline = self._wall_deadline = None

    def _receipt(self, now, wall, state, receipt):
        times = self.times
        held, refusal, waiting = receipt(self.plan)
        if refusal:
            return self._refuse(PLAN_FAILED, refusal)
        if held:
            reason = self._not_ready(state)
            if reason:
                # Moved while the consumers took the plan: it no longer starts where it is.
                return self._refuse(ABORTED, f'refused: {reason}')
            # TAKEOFF starts takeoff_lead_s ahead: the WBIC gets the phase before its start
            # (holding the plan's first knot until then) instead of a few ticks into it.
            transition, reason = self.machine.execute(
                self.motion, self.plan.liftoff_time, self.plan.touchdown_time,
                now + times.takeoff_lead_s)
            if transition is None:
                return self._refuse(ABORTED, reason)
            self.stage = DONE
            return Step(TAKEOFF, plan=self.plan, transition=transition)
        if (now > self._deadline and wall > self._wall_minimum) or wall > self._wall_deadline:
            return self._refuse(PLAN_FAILED, (
                f'no acknowledgement of the plan on {graph.PLAN_ACK} from '
                f'{", ".join(waiting)} within {times.plan_ack_wait_s:.2f} s of sim and wall '
                f'time'))
        if times.plan_republish_s > 0.0 and now - self._published >= times.plan_republish_s:
            # A plan or an ack lost (or a consumer not up yet): the same plan again, with the
            # same stamp; each consumer acknowledges it again.
            self._published = now
            return Step(PUBLISH, plan=self.plan, reason=(
                f'no plan receipt from {", ".join(waiting)} after '
                f'{times.plan_republish_s:.2f} s: publishing the plan again'))
        return Step(WAIT)

    def _not_ready(self, state):
        return not_ready(self.machine, state, True, self._surface_height, self._limits)

    def _refuse(self, outcome, reason):
        self.stage = DONE
        return Step(REFUSE, outcome=outcome, reason=reason)
