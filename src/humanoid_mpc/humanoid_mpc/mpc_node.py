"""Landing MPC node: solves the lumped-mass MPC at rate_hz of sim time while the robot lands.

Inputs: /robot_state (the sim's published state only) and /control_phase. The solve is driven
by the state stream, not by a timer: the first state whose stamp reaches the next 1/rate_hz
boundary of sim time is solved, so the solutions sit on the sim clock whatever the machine's
load. The lumped-mass state comes from the state through Pinocchio (CoM position and velocity,
contact points by forward kinematics of the one robot description); the lumped inertia is the
composite (centroidal) inertia of the robot at its touchdown posture.
"""
import dataclasses
import os

import numpy as np
from rcl_interfaces.msg import SetParametersResult
from rclpy.node import Node

from humanoid_actuators import default_config_path, load_default_model
from humanoid_description import graph
from humanoid_description.model import load_pinocchio_model
from humanoid_mpc.config import MpcConfig, load_mpc_config
from humanoid_mpc.landing_controller import LandingController, stamp_seconds
from humanoid_msgs.msg import ControlPhase, MotionPlan, MpcSolution, PlanAck, RobotState

# full_contact_landing: see LandingController.
NODE_DEFAULTS = {'active_in_stand': False, 'stale_state_s': 0.02, 'full_contact_landing': True}


class MpcNode(Node):
    """The landing MPC of Section III-B as a node (the work: LandingController)."""

    def __init__(self):
        super().__init__('mpc_node')
        for name, value in {**_config_defaults(), **NODE_DEFAULTS}.items():
            self.declare_parameter(name, value)
        self.add_on_set_parameters_callback(self._on_set_parameters)
        config = self._config()
        self.landing = LandingController(
            config, load_pinocchio_model(load_default_model().reflected_inertia),
            self.get_parameter('full_contact_landing').value)
        self.phase = None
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
    def _config(self, overrides=None):
        values = {n: self.get_parameter(n).value for n in _config_defaults()}
        values.update(overrides or {})
        values['q_diag'] = tuple(values['q_diag'])
        values['body_inertia'] = tuple(values['body_inertia'])
        return MpcConfig.from_parameters(values)

    def _on_set_parameters(self, parameters):
        overrides = {p.name: p.value for p in parameters if p.name in _config_defaults()}
        for p in parameters:
            if p.name == 'stale_state_s' and not p.value > 0.0:
                return SetParametersResult(successful=False, reason='stale_state_s must be > 0')
        try:
            config = self._config(overrides)
        except (ValueError, TypeError) as error:
            return SetParametersResult(successful=False, reason=str(error))
        # Takes effect at the next touchdown (the next restart builds its MPC for this config).
        self.landing.config = config
        for p in parameters:
            if p.name == 'full_contact_landing':
                self.landing.full_contact_landing = bool(p.value)
        return SetParametersResult(successful=True)

    # ----------------------------------------------------------------- callbacks
    def _on_phase(self, msg):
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
        self.plan_ack_pub.publish(graph.plan_ack_message(
            self.get_name(), msg, self.get_clock().now().to_msg(), reason))

    def _active(self):
        if self.phase == ControlPhase.LANDING:
            return True
        return self.phase == ControlPhase.STAND and self.get_parameter('active_in_stand').value

    def _on_state(self, state):
        if not self._active():
            return
        now = stamp_seconds(state.header.stamp)
        clock_now = self.get_clock().now().nanoseconds * 1e-9
        stale = self.get_parameter('stale_state_s').value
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


def _config_defaults():
    """Declared parameter defaults: config/mpc.yaml itself (one source of the numbers)."""
    path = os.path.join(os.path.dirname(default_config_path()), 'mpc.yaml')
    values = dataclasses.asdict(load_mpc_config(path))
    return {k: list(v) if isinstance(v, tuple) else v for k, v in values.items()}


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

