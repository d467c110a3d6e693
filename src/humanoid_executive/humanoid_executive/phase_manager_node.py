"""Phase manager node: the contact-phase state machine (phase_machine.py) and /execute_motion.

* /robot_state (and a 10 ms sim-time watchdog for staleness) -> PhaseMachine.step; every switch
  is published on /control_phase (latched) with its cause.
* /execute_motion (ExecuteMotion.action): uses the latest /motion_plan if it matches the goal
  (motion, mode, parameters), else asks /plan_motion; once the robot has stood still, moves
  the plan to where it stands and publishes it on /motion_plan (so the WBIC holds the very
  plan being executed), waits until every plan consumer (WBIC, MPC) has acknowledged it on
  /plan_ack, then STAND -> TAKEOFF (that order is takeoff_sequence.py's, which
  scripts/dev/closed_loop.py steps too) and waits - without blocking anything: the execute
  coroutine awaits futures completed by the state callback - until the motion ends;
  feedback = phase and times; cancel -> safe stand (phase_machine).
* No plan obtainable, or a consumer rejects it or does not acknowledge it within
  plan_ack_wait_s: the goal ends PLAN_FAILED and the robot stays in STAND (damping a standing
  robot would drop it; the WBIC damps if it ever lacks the plan in TAKEOFF).
* A sim reset (control_tick going back) or /phase_manager/reset leaves FALLEN / DAMPING.
EventsExecutor (graph.run_node): nothing here blocks (the execute coroutine awaits futures
and timers), so one thread serves the 500 Hz state stream and the action. A
MultiThreadedExecutor cost this node half a core of the 2-core machine in a graph run (its
Python wait-set machinery on every state message), 1.9x what the SingleThreadedExecutor
costs; the EventsExecutor roughly halves it again (25 -> 17 % of a core). The
callback groups (state and watchdog mutually exclusive, the action and the clients
reentrant) still say what may interleave should the node move to threads again.
"""
import functools
import threading
import time

import numpy as np
from rclpy.action import ActionServer, CancelResponse, GoalResponse
from rclpy.callback_groups import MutuallyExclusiveCallbackGroup, ReentrantCallbackGroup
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.task import Future
from std_msgs.msg import Header
from std_srvs.srv import Trigger

from humanoid_description import graph
from humanoid_description.parameters import ParameterSet, Spec
from humanoid_msgs.action import ExecuteMotion
from humanoid_msgs.msg import ControlPhase, MotionPlan, MpcSolution, PlanAck, RobotState
from humanoid_msgs.srv import PlanMotion
from humanoid_description.robot_state import robot_state_problem, stamp_seconds
from humanoid_executive import phase_machine as pm
from humanoid_executive import plan_frame, takeoff_sequence
from humanoid_executive.messages import phase_inputs_from_msg

MACHINE_PARAMETERS = tuple(pm.PhaseMachineConfig().__dict__)


def parameter_specs():
    """The Spec of every phase_manager_node parameter (config/phase_manager.yaml holds the
    values and why each). Times in s, bounded by 10 s (a landing's limit is 4 s) or, for the
    waits on other processes, 600 s."""
    def seconds(text, high=10.0, **kw):
        return Spec(text, 0.0, high, open_low=True, **kw)
    return {
        'stale_state_s': seconds('sim s after which a state is stale: DAMPING'),
        'liftoff_force_n': Spec('N of the four sensors together below which the feet are off',
                                0.0, 1000.0, open_low=True),
        'liftoff_late_s': seconds('s after the planned lift-off still loaded: ABORTED'),
        'liftoff_early_s': seconds('s before the planned lift-off that open sensors are the '
                                   'crouch'),
        'liftoff_confirm_s': seconds('s the sensors stay open before an early lift-off counts'),
        'flight_timeout_s': seconds('s after the planned touchdown without one: DAMPING'),
        'touchdown_earliest_fraction': Spec('share of the planned flight before which a '
                                            'contact is a dragging foot', 0.0, 1.0,
                                            open_low=True),
        'landing_min_contacts': Spec('contact points that start LANDING', 1, 4),
        'landing_partial_s': seconds('s after the first of them'),
        'mpc_timeout_s': seconds('s of LANDING without an MPC solution: DAMPING'),
        'settle_time_s': seconds('s of stillness that ends the landing'),
        'settle_linear_speed': Spec('m/s below which the base is still', 0.0, 10.0,
                                    open_low=True),
        'settle_angular_speed': Spec('rad/s below which the base is still', 0.0, 10.0,
                                     open_low=True),
        'landing_time_limit_s': seconds('s of LANDING before it ends unsettled', 60.0),
        'fallen_tilt_rad': Spec('torso tilt that is FALLEN, rad', 0.0, 3.1416, open_low=True),
        'fallen_height_m': Spec('base height above the surface below which it is FALLEN, m',
                                0.0, 1.0, open_low=True),
        # 0.6 m: the highest scene box (humanoid_description.model.scene_surface_height).
        'surface_height': Spec('height of the start surface, m', 0.0, 0.6),
        'plan_time_limit_s': Spec("planner time limit of the goals' plans, s (0: the "
                                  "planner's)", 0.0, 600.0),
        'plan_consumers': Spec('nodes that acknowledge a plan before TAKEOFF', kind='str[]'),
        'plan_ack_wait_s': seconds('s of sim and wall time to wait for the acks', 600.0),
        'plan_republish_s': seconds('sim s before the plan is published again'),
        'takeoff_lead_s': seconds('s the TAKEOFF phase is published ahead of its start', 1.0),
        'feedback_period_s': seconds('s between action feedbacks'),
        'watchdog_period_s': seconds('s between staleness checks', 1.0, read_only=True),
        'state_silence_wall_s': seconds('wall s without a state before staleness counts'),
        'sim_lost_wall_s': seconds('wall s without a state in a motion: the sim is lost',
                                   600.0),
        'planner_wait_s': seconds('wall s to wait for the planner', 600.0),
        'plan_response_wall_s': seconds('wall s a plan request may take', 3600.0),
        'stand_still_s': seconds('sim s of stillness before a take-off'),
        'stand_still_wait_s': seconds('sim s a goal waits for it', 600.0),
        'start_tilt_limit_rad': Spec('torso tilt above which a goal is refused, rad', 0.0,
                                     1.0, open_low=True),
        'start_surface_tolerance_m': Spec("m the feet may be off the plan's start surface",
                                          0.0, 0.5, open_low=True),
        'fixed_scene_distance_m': Spec("m a box scene's start may be off the plan's", 0.0,
                                       1.0, open_low=True),
        'fixed_scene_yaw_rad': Spec("rad a box scene's heading may be off the plan's", 0.0,
                                    3.1416, open_low=True),
        'replan_stance_offset_m': Spec("m the feet may stand off a placed plan's stance before "
                                       "it is made again from the measured one", 0.0, 1.0,
                                       open_low=True),
    }


def derive_machine_config(values):
    consumers = values['plan_consumers']
    if not consumers or not all(consumers):
        raise ValueError('plan_consumers must be a non-empty list of node names')
    return pm.PhaseMachineConfig(**{name: values[name] for name in MACHINE_PARAMETERS})


PLAN_ACK_DEPTH = 10                # /plan_ack subscription history: > the consumers
PLAN_IDENTITIES_KEPT = 16          # plans seen on /motion_plan whose acks can still count
SIM_LOST_CHECK_PERIOD_S = 0.5      # wall s between checks of sim_lost_wall_s (a tenth of it)


def plan_matches(plan, goal):
    """Does a MotionPlan message answer an ExecuteMotion goal (motion, mode, parameters)? A plan
    from a measured stance answers only the goal that asked for it."""
    if plan is None or plan.motion != goal.motion or plan.measured_start:
        return False
    if (plan.mode or 'aakd') != (goal.mode or 'aakd'):
        return False
    wanted = dict(zip(goal.parameter_names, goal.parameter_values))
    held = dict(zip(plan.parameter_names, plan.parameter_values))
    return set(wanted) <= set(held) and all(abs(held[k] - v) < 1e-9 for k, v in wanted.items())


def plan_identity(plan):
    """What makes two MotionPlan messages one plan whatever their stamps: the request and the
    solve. The planner publishes a fresh plan stamped on wall time and this node re-publishes
    it stamped on sim time; a consumer may get the two in either order and hold either."""
    stats = plan.stats
    # The frame too: a plan moved to where the robot stands (plan_frame) is not the plan the
    # planner published, although it is the same solve.
    start = plan.knots[0].base_pose if len(plan.knots) else None
    frame = () if start is None else (start.position.x, start.position.y,
                                      start.orientation.z, start.orientation.w)
    return (plan.motion, plan.mode or 'aakd', tuple(plan.parameter_names),
            tuple(plan.parameter_values), len(plan.knots), plan.liftoff_time,
            plan.touchdown_time, stats.solve_time_s, stats.iterations, stats.max_torque_ratio,
            stats.max_dynamics_residual, frame)


def stamp_key(stamp):
    """A builtin_interfaces/Time as a hashable (sec, nanosec)."""
    return (int(stamp.sec), int(stamp.nanosec))


def plan_receipt(acks, identity, identities_by_stamp, consumers):
    """Do the consumers hold the plan of this identity? -> (held, refusal).

    acks: {node: its latest PlanAck}; identities_by_stamp: {stamp_key: plan_identity} of the
    plans seen on /motion_plan. held: every consumer's latest ack is of such a plan and
    accepts it. refusal: non-empty when a consumer rejected it (waiting longer cannot help).
    """
    held = True
    for name in consumers:
        ack = acks.get(name)
        if ack is None or identities_by_stamp.get(stamp_key(ack.plan_stamp)) != identity:
            held = False
            continue
        if not ack.accepted:
            return False, f'{name} rejected the plan: {ack.reason}'
    return held, ''


class PhaseManagerNode(Node):
    def __init__(self):
        super().__init__('phase_manager_node')
        # config/phase_manager.yaml's values, each checked when set; a good change rebuilds
        # the machine's thresholds from all of them (a refused one changes nothing).
        self.params = ParameterSet(self, 'phase_manager.yaml', parameter_specs(),
                                   derive=derive_machine_config, apply=self._apply_config)
        self.machine = pm.PhaseMachine(self.params.derived)
        self._lock = threading.Lock()
        self._state = None
        self._state_time = None
        self._state_wall = 0.0
        self._last_tick = None
        self._mpc_time = None
        self._plan = None                # the latest plan of the planner (its frame)
        self._own_plan_stamps = set()    # stamps of the plans this node published
        # The robot has stood still (stand_still_s) since the sim started or was reset: before
        # that it is settling onto its feet (placed above the ground), and a goal waits for it.
        self._has_stood = False
        self._plan_identities = {}
        # The robot's kinematics: where its contact points stand (plan_frame.measured_pose).
        self._kinematics = plan_frame.ContactKinematics()
        self._plan_acks = {}
        self._goal = None
        self._done = None
        self._last_feedback = -np.inf
        state_group = MutuallyExclusiveCallbackGroup()
        action_group = ReentrantCallbackGroup()
        self._action_group = action_group
        stream, latched = graph.stream_qos(), graph.latched_qos()
        self.phase_pub = self.create_publisher(ControlPhase, graph.CONTROL_PHASE, latched)
        self.heartbeat_pub = self.create_publisher(Header, graph.PHASE_MANAGER_HEARTBEAT,
                                                   graph.latest_state_qos())
        self._heartbeat = None
        self.plan_pub = self.create_publisher(MotionPlan, graph.MOTION_PLAN, latched)
        self.create_subscription(RobotState, graph.ROBOT_STATE, self._on_state,
                                 graph.latest_state_qos(), callback_group=state_group)
        self.create_subscription(MpcSolution, graph.MPC_SOLUTION, self._on_mpc, stream,
                                 callback_group=state_group)
        self.create_subscription(MotionPlan, graph.MOTION_PLAN, self._on_plan, latched,
                                 callback_group=state_group)
        # Latched, one ack per consumer, also from a consumer that acknowledged before this
        # node started; deep enough to keep the acks of every consumer (graph.latched_qos).
        self.create_subscription(PlanAck, graph.PLAN_ACK, self._on_plan_ack,
                                 graph.latched_qos(depth=PLAN_ACK_DEPTH),
                                 callback_group=state_group)
        self.create_timer(self.params['watchdog_period_s'], self._on_watchdog,
                          callback_group=state_group)
        self.create_timer(SIM_LOST_CHECK_PERIOD_S, self._on_sim_lost_check,
                          callback_group=state_group, clock=Clock(clock_type=ClockType.STEADY_TIME))
        self.plan_client = self.create_client(PlanMotion, graph.PLAN_MOTION_SERVICE,
                                              callback_group=action_group)
        self.create_service(Trigger, '~/reset', self._on_reset, callback_group=state_group)
        self.action = ActionServer(self, ExecuteMotion, graph.EXECUTE_MOTION_ACTION,
                                   execute_callback=self._execute,
                                   goal_callback=self._on_goal, cancel_callback=self._on_cancel,
                                   callback_group=action_group)
        self._publish(pm.Transition(pm.STAND, pm.STAND, 'start', 0.0))

    # ----- parameters -----
    def _apply_config(self, config, values, changed):
        self.machine.config = config

    # ----- inputs -----
    def _now(self):
        return self.get_clock().now().nanoseconds * 1e-9

    def _inputs(self, now):
        return phase_inputs_from_msg(self._state, now,
                                     self.params['surface_height'], self._mpc_time)

    def _on_state(self, msg):
        problem = robot_state_problem(msg)
        if problem:
            # Not taken as the latest state: a sim whose states all go bad falls silent here,
            # and the watchdog's staleness moves to DAMPING (a stray bad message does not).
            self.get_logger().error(f'refusing a malformed robot state (tick '
                                    f'{msg.control_tick}): {problem}',
                                    throttle_duration_sec=1.0)
            return
        with self._lock:
            if self._last_tick is not None and msg.control_tick < self._last_tick:
                self._mpc_time = None
                self._has_stood = False
                if self.machine.phase != pm.STAND or self.machine.motion is not None:
                    self._publish(self.machine.reset(stamp_seconds(msg.header.stamp),
                                                     'sim reset'))
            self._last_tick = msg.control_tick
            self._state = msg
            stamp = stamp_seconds(msg.header.stamp)
            if self._heartbeat is None or stamp - self._heartbeat >= graph.HEARTBEAT_PERIOD_S \
                    or stamp < self._heartbeat:
                self._heartbeat = stamp
                self.heartbeat_pub.publish(Header(stamp=msg.header.stamp,
                                                  frame_id=self.machine.phase_name))
            self._state_time = stamp_seconds(msg.header.stamp)
            self._state_wall = time.monotonic()
            # The machine runs on the state's own stamp: this node is not in the lock-step,
            # and a backlog of states behind /clock must not read as a stale state.
            self._step(self._state_time)
            if not self._has_stood:
                self._has_stood = self.machine.standing_still(self._state_time,
                                                              self.params['stand_still_s'])

    def _on_watchdog(self):
        # Stale state = the sim clock ran on while no state arrived for state_silence_wall_s of
        # wall time. This node is outside the lock-step and may lag a loaded machine by several
        # ticks; only a real silence of the state stream (sim or link dead) counts.
        with self._lock:
            if self._state is None or time.monotonic() - self._state_wall < \
                    self.params['state_silence_wall_s']:
                return
            self._step(self._now())

    def _on_sim_lost_check(self):
        # On wall time: a dead sim stops the sim clock, and with it every sim-time timer.
        with self._lock:
            silence = time.monotonic() - self._state_wall
            if self._state is None or silence <= self.params['sim_lost_wall_s'] or \
                    self.machine.phase not in (pm.TAKEOFF, pm.FLIGHT, pm.LANDING):
                return
            self._publish(self.machine.fail(f'no robot state for {silence:.1f} s of wall time: '
                                            'the sim is lost', self._now()))
            self._step(self._now())

    def _step(self, now):
        goal = self._goal
        if goal is not None and goal.is_cancel_requested:
            self._publish(self.machine.cancel(now))
        self._publish(self.machine.step(self._inputs(now)))
        self._feedback(now)
        motion = self.machine.motion
        if self._done is not None and motion is not None and motion.outcome is not None \
                and not self._done.done():
            self._done.set_result(motion)

    def _on_mpc(self, msg):
        # Alive: a solution now, or the MPC's own fallback (its last good one, shifted).
        if msg.success or msg.from_fallback:
            self._mpc_time = stamp_seconds(msg.header.stamp)

    def _on_plan(self, msg):
        key = stamp_key(msg.header.stamp)
        if key not in self._own_plan_stamps:
            # A plan moved into the robot's frame is never planned from again.
            self._plan = msg
        self._plan_identities[key] = plan_identity(msg)
        while len(self._plan_identities) > PLAN_IDENTITIES_KEPT:
            del self._plan_identities[next(iter(self._plan_identities))]     # the oldest

    def _on_plan_ack(self, msg):
        self._plan_acks[msg.node] = msg

    def _on_reset(self, request, response):
        with self._lock:
            self._publish(self.machine.reset(self._now(), 'reset service'))
        response.success, response.message = True, 'phase manager back in STAND'
        return response

    def _publish(self, transition):
        if transition is None:
            return
        msg = ControlPhase()
        msg.header.stamp = self.get_clock().now().to_msg()
        msg.phase, msg.previous_phase = transition.phase, transition.previous
        msg.phase_name, msg.cause = transition.name, transition.cause
        msg.phase_start_time = float(transition.time)
        motion = self.machine.motion
        msg.motion = motion.name if motion is not None and transition.phase != pm.STAND else ''
        self.phase_pub.publish(msg)
        text = f'{pm.PHASE_NAMES[transition.previous]} -> {transition.name}: {transition.cause}'
        if transition.phase in pm.TERMINAL:
            self.get_logger().error(text)
        else:
            self.get_logger().info(text)

    def _feedback(self, now):
        goal = self._goal
        motion = self.machine.motion
        if goal is None or motion is None or not goal.is_active:
            return
        if now - self._last_feedback < self.params['feedback_period_s']:
            return
        self._last_feedback = now
        feedback = ExecuteMotion.Feedback()
        feedback.phase = self.machine.phase
        feedback.phase_name = self.machine.phase_name
        feedback.phase_time = float(now - self.machine.phase_start)
        feedback.motion_time = float(now - motion.start_time)
        goal.publish_feedback(feedback)

    # ----- the action -----
    def _on_goal(self, goal):
        # Busy: rejected (one goal at a time). Any other reason not to start (not in STAND,
        # not standing still) is the accepted goal's ABORTED result, with its message.
        if self._goal is not None:
            self.get_logger().warn(f'rejecting {goal.motion!r}: a goal is being executed')
            return GoalResponse.REJECT
        return GoalResponse.ACCEPT

    def _on_cancel(self, goal_handle):
        return CancelResponse.ACCEPT

    async def _pause(self, seconds, wall=False):
        """Await seconds of sim time (the node's clock), or with wall=True of steady wall time
        (for polls that must go on while the sim clock stands: a sim not started yet, or
        stopped), never blocking a callback."""
        done = Future()
        clock = Clock(clock_type=ClockType.STEADY_TIME) if wall else None
        timer = self.create_timer(max(seconds, 1e-3), functools.partial(_complete, done),
                                  callback_group=self._action_group, clock=clock)
        await done
        self.destroy_timer(timer)

    def _result(self, outcome, message, motion=None):
        result = ExecuteMotion.Result()
        result.success = outcome == pm.STOOD
        result.outcome, result.message = outcome, message
        if motion is not None:
            result.liftoff_time = float(motion.liftoff_at or 0.0)
            result.touchdown_time = float(motion.touchdown_at or 0.0)
            result.settle_time = float(motion.settle_at or 0.0)
        return result

    async def _wait_for_planner(self, timeout):
        # Discovery is per participant: the planner may be up for others but not yet seen
        # here. Wait on a wall-clock timer (the sim clock may not be running), never blocking.
        deadline = time.monotonic() + timeout
        while not self.plan_client.service_is_ready():
            if time.monotonic() > deadline:
                return False
            await self._pause(0.1, wall=True)
        return True

    async def _wait_for_sim_clock(self, timeout):
        # With use_sim_time the node's time is 0 until its first /clock; /robot_state can be
        # matched before /clock on a loaded machine. A plan stamped 0 and ack deadlines timed
        # from 0 expire on the first clock message (a graph trial was lost that way).
        deadline = time.monotonic() + timeout
        while self._now() <= 0.0:
            if time.monotonic() > deadline:
                return False
            await self._pause(0.05, wall=True)
        return True

    async def _get_plan(self, request, start=None):
        """The plan of a goal in the planner's frame (canonical: standing at the origin,
        facing +x), or (None, why not); with RobotState ``start``, planned from that measured
        stance. Not published here: the takeoff sequence moves it to the robot first."""
        if not await self._wait_for_sim_clock(self.params['planner_wait_s']):
            return None, 'no sim time: the node has had no /clock message'
        if start is None and plan_matches(self._plan, request):
            return self._plan, ''
        if not await self._wait_for_planner(self.params['planner_wait_s']):
            return None, f'the planner ({graph.PLAN_MOTION_SERVICE}) is not available'
        call = PlanMotion.Request()
        call.motion, call.mode = request.motion, request.mode
        call.parameter_names = list(request.parameter_names)
        call.parameter_values = list(request.parameter_values)
        call.time_limit_s = float(self.params['plan_time_limit_s'])
        call.use_cache = True
        if start is not None:
            call.start_base_pose = start.base_pose
            call.start_joint_position = list(start.joint_position)
        future = self.plan_client.call_async(call)
        # A planner killed while it holds the request never answers: wait while its service
        # is there (DDS drops a killed participant when its lease runs out) and at most
        # plan_response_wall_s.
        deadline = time.monotonic() + self.params['plan_response_wall_s']
        while not future.done():
            if not self.plan_client.service_is_ready():
                self.plan_client.remove_pending_request(future)
                return None, f'the planner ({graph.PLAN_MOTION_SERVICE}) went away'
            if time.monotonic() > deadline:
                self.plan_client.remove_pending_request(future)
                return None, (f'no answer from the planner within '
                              f'{self.params["plan_response_wall_s"]:.0f} s of wall time')
            await self._pause(0.1, wall=True)
        response = future.result()
        if response is None or not response.success:
            return None, f'planning failed: {getattr(response, "message", "no response")}'
        if start is None:
            with self._lock:
                self._plan = response.plan
        return response.plan, ''

    def _start_limits(self):
        return takeoff_sequence.start_limits(self.params)

    def _not_ready(self):
        """'' if a goal can start now (STAND, the robot standing still), else why not."""
        with self._lock:
            return takeoff_sequence.not_ready(self.machine, self._state, self._has_stood,
                                              self.params['surface_height'],
                                              self._start_limits())

    def _place_plan(self, plan, state):
        """takeoff_sequence.place_plan, stamped now and known as this node's own (the lock
        held)."""
        moved, reason = takeoff_sequence.place_plan(plan, state, self._kinematics,
                                                    self._start_limits())
        if moved is None:
            return None, reason
        moved.header.stamp = self.get_clock().now().to_msg()
        moved.header.frame_id = 'world'
        self._own_plan_stamps.add(stamp_key(moved.header.stamp))
        self._on_plan(moved)
        start = plan_frame.plan_start_pose(moved)
        self.get_logger().info(
            f'{plan.motion}: plan moved to the robot: start ({start.x:.3f}, {start.y:.3f}) m, '
            f'heading {start.yaw:.3f} rad' + (' (box scene: plan frame kept)'
                                              if takeoff_sequence.box_scene(plan) else ''))
        return moved, ''

    def _needs_replan(self, plan, state):
        """'' or why a placed plan is to be made again from the measured stance: the feet
        stand more than replan_stance_offset_m off its stance (a box scene's plan stays)."""
        if takeoff_sequence.box_scene(plan) or plan.measured_start:
            return ''
        offset = takeoff_sequence.stance_offset(plan, state, self._kinematics)
        limit = self.params['replan_stance_offset_m']
        if offset <= limit:
            return ''
        return (f'the feet stand {offset:.3f} m off the plan\'s stance (limit {limit:.3f} m): '
                f'planning from where the robot stands')

    def _receipt(self, plan):
        """(held, refusal, waiting) of the plan consumers for plan (the lock held)."""
        consumers = list(self.params['plan_consumers'])
        identity = plan_identity(plan)
        held, refusal = plan_receipt(self._plan_acks, identity, self._plan_identities,
                                     consumers)
        waiting = [name for name in consumers if not plan_receipt(
            self._plan_acks, identity, self._plan_identities, [name])[0]]
        return held, refusal, waiting

    async def _take_off(self, goal_handle, plan):
        """Step the takeoff_sequence from the planner's plan to TAKEOFF (-> None, with
        self._done waiting for the motion's end) or to a refusal (-> the result)."""
        sequence = takeoff_sequence.TakeoffSequence(
            self.machine, goal_handle.request.motion,
            takeoff_sequence.SequenceTimes.from_values(self.params),
            functools.partial(self._place_plan, plan), self.params['surface_height'],
            self._start_limits(), needs_replan=self._needs_replan)
        while True:
            if goal_handle.is_cancel_requested:
                goal_handle.canceled()
                return self._result(pm.CANCELED, 'canceled before take-off')
            with self._lock:
                step = sequence.advance(self._now(), time.monotonic(), self._state,
                                        self._receipt)
                if step.action == takeoff_sequence.TAKEOFF:
                    self._done = Future()
                    self._publish(step.transition)
                    return None
            if step.action == takeoff_sequence.REFUSE:
                self.get_logger().error(f'{goal_handle.request.motion}: {step.reason}')
                goal_handle.abort()
                return self._result(step.outcome, step.reason)
            if step.action == takeoff_sequence.PUBLISH:
                if step.reason:
                    self.get_logger().warn(step.reason)
                self.plan_pub.publish(step.plan)
            if step.action == takeoff_sequence.REPLAN:
                self.get_logger().info(f'{goal_handle.request.motion}: {step.reason}')
                replan, reason = await self._get_plan(goal_handle.request, start=step.state)
                if replan is None:
                    goal_handle.abort()
                    return self._result(pm.PLAN_FAILED, f'from the measured stance: {reason}')
                with self._lock:
                    sequence.replanned(functools.partial(self._place_plan, replan))
                continue
            # On wall time: a sim that stops leaves the sim clock (and a sim-time wait)
            # standing; the sequence's deadlines bound both.
            await self._pause(0.005 if sequence.stage == takeoff_sequence.RECEIPT else 0.02,
                              wall=True)

    async def _execute(self, goal_handle):
        request = goal_handle.request
        self._goal = goal_handle

        def refuse(outcome, reason):
            self.get_logger().error(f'{request.motion}: {reason}')
            goal_handle.abort()
            return self._result(outcome, reason)
        try:
            # A motion starts from a robot standing still, wherever it stands: a goal given
            # while it moves (pushed, still landing) is refused, not held until it stops.
            reason = self._not_ready()
            if reason:
                return refuse(pm.ABORTED, f'refused: {reason}')
            plan, reason = await self._get_plan(request)
            if plan is None:
                return refuse(pm.PLAN_FAILED, reason)
            refused = await self._take_off(goal_handle, plan)
            if refused is not None:
                return refused
            motion = await self._done
            result = self._result(motion.outcome, motion.message, motion)
            if motion.outcome == pm.CANCELED:
                goal_handle.canceled()
            elif result.success:
                goal_handle.succeed()
            else:
                goal_handle.abort()
            return result
        finally:
            self._goal = None
            self._done = None


def _complete(future):
    if not future.done():
        future.set_result(True)


def main(args=None):
    graph.run_node(PhaseManagerNode, args, executor_kind='events')


if __name__ == '__main__':
    main()
