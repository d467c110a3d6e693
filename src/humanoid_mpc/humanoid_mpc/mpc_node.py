"""Landing MPC node: solves the lumped-mass MPC at rate_hz of sim time while the robot lands.

Inputs: /robot_state (the sim's published state only) and /control_phase. The solve is driven
by the state stream, not by a timer: the first state whose stamp reaches the next 1/rate_hz
boundary of sim time is solved, so the solutions sit on the sim clock whatever the machine's
load. The lumped-mass state comes from the state through Pinocchio (CoM position and velocity,
contact points by forward kinematics of the one robot description); the lumped inertia is the
composite (centroidal) inertia of the robot at its touchdown posture.
"""
import numpy as np
from rclpy.node import Node

from humanoid_actuators import load_default_model
from humanoid_description import graph
from humanoid_description.model import load_pinocchio_model
from humanoid_description.parameters import ParameterSet, Spec
from humanoid_mpc.config import NODE_ONLY_PARAMETERS, MpcConfig, robot_lumped_mass
from humanoid_mpc.lumped_mass import DISCRETISATIONS, STATE_DIM
from humanoid_mpc.landing_controller import LandingController, stamp_seconds
from humanoid_msgs.msg import ControlPhase, MotionPlan, MpcSolution, PlanAck, RobotState

def parameter_specs():
    """The Spec of every mpc_node parameter (config/mpc.yaml holds the values and why each)."""
    return {
        'dt': Spec('MPC step, s', 0.0, 1.0, open_low=True),
        'horizon': Spec('MPC steps', 1, 100),
        # 500 Hz: the control rate; a faster MPC has no newer state to solve on.
        'rate_hz': Spec('solves per s of sim time', 0.0, 500.0, open_low=True),
        'impact_resolve_s': Spec('s after touchdown of the second solve', 0.0, 1.0),
        # mu <= 2: above any rubber-on-floor friction (the sim's surfaces are 0.6-1.0).
        'mu': Spec('friction pyramid coefficient', 0.0, 2.0, open_low=True),
        'f_z_min': Spec('least normal force per contact, N', 0.0, 1000.0),
        'f_z_max': Spec('largest normal force per contact, N', 0.0, 5000.0, open_low=True),
        'q_diag': Spec('state weights of eq. (20)', 0.0, 1.0e8, length=STATE_DIM),
        'r_weight': Spec('force weight of eq. (20)', 0.0, 1.0e3, open_low=True),
        'height_offset': Spec('m the landing reference stands below the stand height', 0.0,
                              0.5),
        'pitch_limit': Spec('rad, largest landing pitch of the reference (< pi/2)', 0.0, 1.5,
                            open_low=True),
        'discretisation': Spec('lumped-mass discretisation', choices=DISCRETISATIONS),
        'osqp_eps_abs': Spec('OSQP absolute tolerance', 0.0, 1.0, open_low=True),
        'osqp_eps_rel': Spec('OSQP relative tolerance', 0.0, 1.0),
        'osqp_max_iter': Spec('OSQP iteration limit', 1, 1000000),
        'osqp_polishing': Spec('OSQP solution polishing'),
        'osqp_time_limit_s': Spec('OSQP wall time limit, s (0: none)', 0.0, 10.0),
        'full_contact_landing': Spec('every contact point counts from the touchdown on'),
        'active_in_stand': Spec('solve in STAND too'),
        'stale_state_s': Spec('a state older than this (s of sim time) is not solved on', 0.0,
                              1.0, open_low=True),
    }


class MpcNode(Node):
    """The landing MPC of Section III-B as a node (the work: LandingController)."""

    def __init__(self):
        super().__init__('mpc_node')
        # config/mpc.yaml's values, each checked when set; a good change rebuilds the MpcConfig
        # from all of them (a refused one changes nothing).
        self._robot = robot_lumped_mass()
        self.params = ParameterSet(self, 'mpc.yaml', parameter_specs(), derive=self._config,
                                   apply=self._apply_config)
        config = self.params.derived
        self.landing = LandingController(
            config, load_pinocchio_model(load_default_model().reflected_inertia),
            self.params['full_contact_landing'])
        self.phase = None
        self._state_stamp = None    # sim s of the latest robot state heard
        self._unacknowledged = None  # a plan whose ack waits for the first robot state
        self.solution_pub = self.create_publisher(MpcSolution, graph.MPC_SOLUTION,
                                                  graph.stream_qos())
        self.plan_ack_pub = self.create_publisher(PlanAck, graph.PLAN_ACK, graph.latched_qos())
        self.create_subscription(RobotState, graph.ROBOT_STATE, self._on_state,
                                 graph.latest_state_qos())
        self.create_subscription(ControlPhase, graph.CONTROL_PHASE, self._on_phase,
                                 graph.latched_qos())
        self.create_subscription(MotionPlan, graph.MOTION_PLAN, self._on_plan,
                                 graph.latched_qos())
        self.get_logger().info(f'MPC ready: dt {config.dt} s, horizon '
                               f'{config.horizon}, {config.rate_hz} Hz of sim time')

    # ----------------------------------------------------------------- parameters
    def _config(self, values):
        config = {name: value for name, value in values.items()
                  if name not in NODE_ONLY_PARAMETERS}
        config['q_diag'] = tuple(config['q_diag'])
        return MpcConfig.from_parameters({**config, **self._robot})

    def _apply_config(self, config, values, changed):
        # Takes effect at the next touchdown (the next restart builds its MPC for this config).
        self.landing.config = config
        self.landing.full_contact_landing = bool(values['full_contact_landing'])

    # ----------------------------------------------------------------- callbacks
    def _on_phase(self, msg):
        if msg.phase > ControlPhase.DAMPING:
            self.get_logger().error(f'ignoring a control phase of unknown value {msg.phase}')
            return
        entering_landing = msg.phase == ControlPhase.LANDING and self.phase != msg.phase
        self.phase = msg.phase
        if entering_landing or msg.phase not in (ControlPhase.LANDING, ControlPhase.STAND):
            # Latch the touchdown reference from the first state of LANDING.
            self.landing.restart()

    def _on_plan(self, msg):
        # Acknowledged so that the phase manager starts no take-off on a plan this node lacks.
        reason = ''
        try:
            self.landing.set_landing_orientation(msg.landing_base_orientation)
        except ValueError as error:
            reason = f'plan landing orientation unusable: {error}'
            self.get_logger().warn(reason)
        if reason or self._hears_state():
            self._acknowledge(msg, reason)
            return
        # Held until a state comes: the receipt also says this node can land the plan (DDS
        # can deliver the plan before the sim's state, and a landing without state has no
        # solution).
        self._unacknowledged = msg
        self.get_logger().info(f'{msg.motion}: plan held; acknowledged at the first robot '
                               f'state')

    def _acknowledge(self, plan, reason=''):
        self.plan_ack_pub.publish(graph.plan_ack_message(
            self.get_name(), plan, self.get_clock().now().to_msg(), reason))

    def _hears_state(self):
        """Whether a robot state came within stale_state_s of sim time."""
        clock_now = self.get_clock().now().nanoseconds * 1e-9
        return (self._state_stamp is not None
                and clock_now - self._state_stamp <= self.params['stale_state_s'])

    def _active(self):
        if self.phase == ControlPhase.LANDING:
            return True
        return self.phase == ControlPhase.STAND and self.params['active_in_stand']

    def _on_state(self, state):
        now = stamp_seconds(state.header.stamp)
        self._state_stamp = now
        if self._unacknowledged is not None:
            plan, self._unacknowledged = self._unacknowledged, None
            self._acknowledge(plan)
        if not self._active():
            return
        clock_now = self.get_clock().now().nanoseconds * 1e-9
        stale = self.params['stale_state_s']
        if clock_now - now > stale and clock_now > 0.0:
            self.get_logger().warn(f'state {1e3 * (clock_now - now):.0f} ms old: no solve',
                                   throttle_duration_sec=1.0)
            return
        step = self.landing.on_state(state)
        if step.started:
            self.get_logger().info(step.started)
        if step.note:
            self.get_logger().warn(step.note, throttle_duration_sec=1.0)
        if step.solution is None:
            return
        self.solution_pub.publish(solution_message(state, step.mask, step.solution))
        if not step.solution.success:
            self.get_logger().warn(f'MPC: {step.solution.status}', throttle_duration_sec=1.0)


def solution_message(state, mask, solution):
    """The MpcSolution message of a solve on RobotState ``state`` with contact ``mask``."""
    msg = MpcSolution()
    msg.header.stamp = state.header.stamp
    msg.header.frame_id = 'world'
    msg.control_tick = state.control_tick
    msg.dt = float(solution.dt)
    msg.horizon = int(solution.forces.shape[0])
    msg.contact_mask = [bool(m) for m in mask]
    msg.contact_force = solution.forces.ravel().tolist()
    msg.reference_state = np.asarray(solution.reference_states).ravel().tolist()
    msg.predicted_state = np.asarray(solution.predicted_states).ravel().tolist()
    msg.success = bool(solution.success)
    msg.from_fallback = bool(solution.from_fallback)
    msg.status = solution.status
    msg.solve_time_s = float(solution.solve_time_s)
    msg.iterations = int(solution.iterations)
    return msg


def main(args=None):
    graph.run_node(MpcNode, args, executor_kind='events')


if __name__ == '__main__':
    main()

