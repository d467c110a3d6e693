"""Landing MPC node: solves the lumped-mass MPC at 10 Hz of sim time while the robot lands.

Inputs: /robot_state (the sim's published state only) and /control_phase. The solve is driven
by the state stream, not by a timer: the first state whose stamp reaches the next 1/rate_hz
boundary of sim time is solved, so the solutions sit on the sim clock whatever the machine's
load. The lumped-mass state comes from the state through Pinocchio (CoM position and velocity,
contact points by forward kinematics of the one robot description); the lumped inertia is the
composite (centroidal) inertia of the robot at its touchdown posture.
"""
import dataclasses
import math
import os

import numpy as np
import pinocchio as pin
from rcl_interfaces.msg import SetParametersResult
from rclpy.node import Node

from humanoid_actuators import default_config_path, load_default_model
from humanoid_description import graph
from humanoid_description.joints import CONTACT_NAMES, NUM_JOINTS
from humanoid_description.model import load_pinocchio_model
from humanoid_mpc.config import MpcConfig, load_mpc_config
from humanoid_mpc.landing_qp import LandingMpc, NoContactError
from humanoid_mpc.reference import LandingReference
from humanoid_mpc.rotation import rotation_to_euler_zyx
from humanoid_msgs.msg import ControlPhase, MotionPlan, MpcSolution, RobotState

# full_contact_landing: plan on all four contact points once LANDING began (the paper starts
# the landing controller on full contact); the sensors' flags then only gate the start.
NODE_DEFAULTS = {'active_in_stand': False, 'stale_state_s': 0.02, 'full_contact_landing': True}


def stamp_seconds(stamp):
    return stamp.sec + stamp.nanosec * 1e-9


class LumpedMassEstimator:
    """RobotState -> lumped-mass state x = [Theta, p, omega, p_dot] and the contact points."""

    def __init__(self, model):
        self.model = model
        self.data = model.createData()
        self.contact_frames = [model.getFrameId(name) for name in CONTACT_NAMES]

    def configuration(self, state):
        """Pinocchio q and v (local base velocity) of a RobotState; ValueError if not finite."""
        joints_q = np.asarray(state.joint_position, dtype=float)
        joints_v = np.asarray(state.joint_velocity, dtype=float)
        if joints_q.shape != (NUM_JOINTS,) or joints_v.shape != (NUM_JOINTS,):
            raise ValueError(f'state has {joints_q.size} joint positions, expected {NUM_JOINTS}')
        pose, twist = state.base_pose, state.base_twist
        position = np.array([pose.position.x, pose.position.y, pose.position.z])
        quat = np.array([pose.orientation.x, pose.orientation.y, pose.orientation.z,
                         pose.orientation.w])
        linear = np.array([twist.linear.x, twist.linear.y, twist.linear.z])
        angular = np.array([twist.angular.x, twist.angular.y, twist.angular.z])
        values = np.concatenate([joints_q, joints_v, position, quat, linear, angular])
        if not np.all(np.isfinite(values)):
            raise ValueError('state holds NaN or inf')
        norm = np.linalg.norm(quat)
        if not 0.5 < norm < 1.5:
            raise ValueError(f'base quaternion norm {norm:.3f} is not a rotation')
        quat /= norm
        rotation = pin.Quaternion(quat[3], quat[0], quat[1], quat[2]).matrix()
        q = np.concatenate([position, quat, joints_q])
        v = np.concatenate([rotation.T @ linear, rotation.T @ angular, joints_v])
        return q, v, rotation, angular

    def estimate(self, state, near_euler=None):
        """(x (12,), contacts (4, 3), centroidal inertia at this posture (3, 3) in base axes)."""
        q, v, rotation, omega_world = self.configuration(state)
        pin.centerOfMass(self.model, self.data, q, v)
        pin.framesForwardKinematics(self.model, self.data, q)
        contacts = np.array([self.data.oMf[f].translation for f in self.contact_frames])
        euler = rotation_to_euler_zyx(rotation, near=near_euler)
        x = np.concatenate([euler, self.data.com[0], omega_world, self.data.vcom[0]])
        return x, contacts, rotation

    def body_inertia(self, state):
        """Composite rigid-body inertia about the CoM, in the base frame, at this posture."""
        q, v, rotation, _ = self.configuration(state)
        pin.ccrba(self.model, self.data, q, v)
        inertia_world = self.data.Ig.inertia  # centroidal frame: world-aligned axes
        return rotation.T @ inertia_world @ rotation


def landing_tilt_of(orientation):
    """(roll, pitch) ZYX of a geometry_msgs Quaternion (ValueError if not a rotation)."""
    quat = np.array([orientation.x, orientation.y, orientation.z, orientation.w], dtype=float)
    norm = np.linalg.norm(quat)
    if not (np.all(np.isfinite(quat)) and 0.5 < norm < 1.5):
        raise ValueError(f'quaternion {quat} is not a rotation')
    quat /= norm
    rotation = pin.Quaternion(quat[3], quat[0], quat[1], quat[2]).matrix()
    euler = rotation_to_euler_zyx(rotation)
    return float(euler[0]), float(euler[1])


class MpcNode(Node):
    """The landing MPC of Section III-B as a node."""

    def __init__(self):
        super().__init__('mpc_node')
        for name, value in {**_config_defaults(), **NODE_DEFAULTS}.items():
            self.declare_parameter(name, value)
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self.config = self._config()
        self.estimator = LumpedMassEstimator(
            load_pinocchio_model(load_default_model().reflected_inertia))
        self.mpc = None
        self.reference = None
        self.phase = None
        self.next_solve_time = None
        self.last_euler = None
        self.landing_tilt = None       # (roll, pitch) of the latest plan's landing posture
        self.solution_pub = self.create_publisher(MpcSolution, graph.MPC_SOLUTION,
                                                  graph.stream_qos())
        self.create_subscription(RobotState, graph.ROBOT_STATE, self._on_state,
                                 graph.latest_state_qos())
        self.create_subscription(ControlPhase, graph.CONTROL_PHASE, self._on_phase,
                                 graph.latched_qos())
        self.create_subscription(MotionPlan, graph.MOTION_PLAN, self._on_plan,
                                 graph.latched_qos())
        self.get_logger().info(f'MPC ready: dt {self.config.dt} s, horizon '
                               f'{self.config.horizon}, {self.config.rate_hz} Hz of sim time')

    # ----------------------------------------------------------------- parameters
    def _config(self):
        names = _config_defaults().keys()
        values = {n: self.get_parameter(n).value for n in names}
        values['q_diag'] = tuple(values['q_diag'])
        values['body_inertia'] = tuple(values['body_inertia'])
        return MpcConfig.from_parameters(values)

    def _on_set_parameters(self, parameters):
        values = {n: self.get_parameter(n).value for n in _config_defaults()}
        for p in parameters:
            if p.name in values:
                values[p.name] = p.value
            elif p.name == 'stale_state_s' and not p.value > 0.0:
                return SetParametersResult(successful=False, reason='stale_state_s must be > 0')
        try:
            values['q_diag'] = tuple(values['q_diag'])
            values['body_inertia'] = tuple(values['body_inertia'])
            MpcConfig.from_parameters(values)
        except (ValueError, TypeError) as error:
            return SetParametersResult(successful=False, reason=str(error))
        return SetParametersResult(successful=True)

    # ----------------------------------------------------------------- callbacks
    def _on_phase(self, msg):
        entering_landing = msg.phase == ControlPhase.LANDING and self.phase != msg.phase
        self.phase = msg.phase
        if entering_landing:
            # Latch the touchdown reference from the first state of LANDING.
            self.reference = None
            self.next_solve_time = None
        if msg.phase not in (ControlPhase.LANDING, ControlPhase.STAND):
            self.reference = None

    def _on_plan(self, msg):
        try:
            self.landing_tilt = landing_tilt_of(msg.landing_base_orientation)
        except ValueError as error:
            self.landing_tilt = None
            self.get_logger().warn(f'plan landing orientation ignored: {error}')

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
        if self.next_solve_time is not None and now < self.next_solve_time - 1e-6:
            return
        try:
            x, contacts, _ = self.estimator.estimate(state, self.last_euler)
        except ValueError as error:
            self.get_logger().warn(f'refused state (tick {state.control_tick}): {error}',
                                   throttle_duration_sec=1.0)
            return
        mask = np.array(state.foot_contact, dtype=bool)
        if self.reference is not None and self.get_parameter('full_contact_landing').value:
            mask[:] = True
        if self.reference is None:
            if not mask.any():
                self.get_logger().warn('LANDING with no foot in contact: waiting',
                                       throttle_duration_sec=1.0)
                return
            self._start_landing(state, x)
            if self.get_parameter('full_contact_landing').value:
                mask[:] = True
        period = 1.0 / self.config.rate_hz
        if self.next_solve_time is None:
            self.next_solve_time = now + period
        else:
            # The next boundary after now (a boundary missed for lack of states is skipped,
            # not caught up with a burst of solves).
            self.next_solve_time += period * max(1.0, math.floor(
                (now - self.next_solve_time) / period + 1e-9) + 1.0)
        try:
            # The paper's set-point: the CoM over the centre of all four contact points.
            reference = self.reference.trajectory(contacts, self.config.horizon)
            solution = self.mpc.solve(x, contacts, mask, reference)
        except NoContactError as error:
            self.get_logger().warn(f'no solve: {error}', throttle_duration_sec=1.0)
            return
        except ValueError as error:
            self.get_logger().warn(f'no solve (tick {state.control_tick}): {error}',
                                   throttle_duration_sec=1.0)
            return
        self.last_euler = x[0:3]
        self.solution_pub.publish(self._message(state, mask, solution))
        if not solution.success:
            self.get_logger().warn(f'MPC: {solution.status}', throttle_duration_sec=1.0)

    def _start_landing(self, state, x):
        inertia = self.estimator.body_inertia(state)
        config = self.config
        values = {f: getattr(config, f) for f in _config_defaults()}
        values['body_inertia'] = (inertia[0, 0], inertia[1, 1], inertia[2, 2],
                                  inertia[0, 1], inertia[0, 2], inertia[1, 2])
        values['mass'] = float(sum(i.mass for i in self.estimator.model.inertias))
        self.mpc = LandingMpc(MpcConfig.from_parameters(values))
        self.reference = LandingReference(x, config.height_offset, config.pitch_limit,
                                          self.landing_tilt)
        self.get_logger().info(
            f'landing: touchdown CoM height {x[5]:.3f} m, reference height '
            f'{self.reference.height:.3f} m, orientation '
            f'{np.round(self.reference.orientation, 3).tolist()}, lumped inertia diag '
            f'{np.round(np.diag(inertia), 4).tolist()} kg m^2')

    def _message(self, state, mask, solution):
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


def _config_defaults():
    """Declared parameter defaults: config/mpc.yaml itself (one source of the numbers)."""
    path = os.path.join(os.path.dirname(default_config_path()), 'mpc.yaml')
    values = dataclasses.asdict(load_mpc_config(path))
    return {k: list(v) if isinstance(v, tuple) else v for k, v in values.items()}


def main(args=None):
    graph.run_node(MpcNode, args)


if __name__ == '__main__':
    main()

