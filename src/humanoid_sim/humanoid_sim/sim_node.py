"""ROS 2 node of the MuJoCo simulator: publishes the robot's state on sim time, applies commands.

Lock-step (default): the state of tick k is published, and tick k advances as soon as a
JointCommand answering tick k arrives (in that subscription's callback), or after
command_timeout_s of wall time with the last good command (logged). Results therefore do not
depend on how busy the machine is. Free-running mode (lock_step false): a wall timer steps at
real_time_factor x real time, whatever the controllers do.
"""
import math
import time

import numpy as np
from builtin_interfaces.msg import Time
from humanoid_msgs.msg import ActuatorState, JointCommand, RobotState
from humanoid_msgs.srv import ApplyPush, ResetSim
from nav_msgs.msg import Odometry
from rcl_interfaces.msg import SetParametersResult
from rclpy.node import Node
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import BatteryState, JointState

from humanoid_actuators import ActuatorModel, Battery, default_config_path
from humanoid_description import graph
from humanoid_description.joints import JOINT_NAMES, NUM_JOINTS
from humanoid_description.model import SCENES
from humanoid_sim.simulator import (HumanoidSimulator, JointCommandArrays, Perturbation,
                                    damping_command)


def stamp_of(seconds):
    """builtin_interfaces/Time of a time in seconds (rounded to the nanosecond first, so that
    1.9999999999997 s of accumulated float time reads 2.0 s, not 1.0 s)."""
    nanoseconds = int(round(seconds * 1e9))
    return Time(sec=nanoseconds // 1_000_000_000, nanosec=nanoseconds % 1_000_000_000)


class SimNode(Node):
    """MuJoCo humanoid with the actuator/battery plugin, on sim time."""

    def __init__(self):
        super().__init__('sim_node')
        self._declare_parameters()
        self.add_on_set_parameters_callback(self._on_set_parameters)
        p = self._params()
        # The parameters read every tick, as the on-set callback last accepted them (a
        # get_parameter per read cost four lookups per 2 ms tick on the lock-step's path).
        self._live = dict(p)
        config_path = p['actuator_config'] or default_config_path()
        perturbation = None
        if p['perturb']:
            perturbation = Perturbation(p['perturb_mass_scale'],
                                        (p['perturb_friction_min'], p['perturb_friction_max']),
                                        p['perturb_joint_noise'], p['perturb_contact_jitter_s'])
        self.sim = HumanoidSimulator(ActuatorModel.from_yaml(config_path),
                                     Battery.from_yaml(config_path), p['scene'],
                                     p['scene_height'], p['physics_rate_hz'],
                                     p['control_rate_hz'], p['ground_friction'],
                                     p['actuator_plugin'], np.random.default_rng(p['seed']),
                                     perturbation)
        self.sim.reset(p['initial_pose'])
        self._last_command_sim_time = 0.0
        self._damping = False
        self._last_tick_wall = time.monotonic()
        self._timeouts = 0
        self._commanded = False

        stream = graph.stream_qos()
        self.clock_pub = self.create_publisher(Clock, graph.CLOCK, graph.clock_qos())
        self.state_pub = self.create_publisher(RobotState, graph.ROBOT_STATE, stream)
        self.joint_state_pub = self.create_publisher(JointState, graph.JOINT_STATES, stream)
        self.odom_pub = self.create_publisher(Odometry, graph.ODOM, stream)
        self.battery_pub = self.create_publisher(BatteryState, graph.BATTERY, stream)
        self.actuator_pub = self.create_publisher(ActuatorState, graph.ACTUATOR_STATE, stream)
        self.create_subscription(JointCommand, graph.JOINT_COMMAND, self._on_joint_command,
                                 stream)
        self.create_service(ResetSim, graph.RESET_SERVICE, self._on_reset)
        self.create_service(ApplyPush, graph.PUSH_SERVICE, self._on_push)
        period = 1.0 / p['control_rate_hz']
        self._watchdog_period = min(0.1, p['command_timeout_s'] / 4)
        if p['lock_step']:
            self.create_timer(self._watchdog_period, self._on_watchdog)
        else:
            self.create_timer(period / p['real_time_factor'], self._on_free_run_tick)
        self.get_logger().info(
            f'sim ready: scene {p["scene"]}, physics {p["physics_rate_hz"]:.0f} Hz, control '
            f'{p["control_rate_hz"]:.0f} Hz, {"lock-step" if p["lock_step"] else "free-run"}, '
            f'actuator plugin {"on" if p["actuator_plugin"] else "off"}')
        self._publish_state()

    # ----------------------------------------------------------------- parameters
    _DEFAULTS = {
        'scene': 'flat', 'scene_height': 0.0, 'initial_pose': 'stand',
        'physics_rate_hz': 1000.0, 'control_rate_hz': 500.0, 'lock_step': True,
        'command_timeout_s': 0.5, 'real_time_factor': 1.0, 'no_command_damping_s': 0.05,
        'damping_kd': 1.0, 'actuator_config': '', 'actuator_plugin': True,
        'ground_friction': 0.8, 'seed': 0, 'perturb': False, 'perturb_mass_scale': 0.05,
        'perturb_friction_min': 0.6, 'perturb_friction_max': 1.0, 'perturb_joint_noise': 0.0,
        'perturb_contact_jitter_s': 0.0, 'clock_rate_hz': 100.0,
    }

    def _declare_parameters(self):
        for name, value in self._DEFAULTS.items():
            self.declare_parameter(name, value)

    def _params(self):
        return {name: self.get_parameter(name).value for name in self._DEFAULTS}

    def _on_set_parameters(self, parameters):
        for parameter in parameters:
            name, value = parameter.name, parameter.value
            if name == 'scene' and value not in SCENES:
                return SetParametersResult(successful=False,
                                           reason=f'scene must be one of {SCENES}')
            if name in ('physics_rate_hz', 'control_rate_hz', 'command_timeout_s',
                        'real_time_factor', 'no_command_damping_s',
                        'clock_rate_hz') and not value > 0.0:
                return SetParametersResult(successful=False, reason=f'{name} must be > 0')
            if name in ('damping_kd', 'perturb_mass_scale', 'perturb_joint_noise',
                        'perturb_contact_jitter_s', 'scene_height') and value < 0.0:
                return SetParametersResult(successful=False, reason=f'{name} must be >= 0')
            if name in ('physics_rate_hz', 'control_rate_hz', 'scene', 'scene_height',
                        'actuator_config', 'actuator_plugin', 'seed', 'perturb') and \
                    hasattr(self, 'sim'):
                return SetParametersResult(successful=False,
                                           reason=f'{name} is fixed after start; use reset')
        if hasattr(self, '_live'):
            self._live.update((parameter.name, parameter.value) for parameter in parameters)
        return SetParametersResult(successful=True)

    # ----------------------------------------------------------------- callbacks
    def _on_joint_command(self, msg):
        lock_step = self._live['lock_step']
        if lock_step and msg.control_tick != self.sim.tick:
            # An answer to an earlier tick (e.g. to a republished state): already superseded.
            return
        try:
            command = self._command_from_msg(msg)
            self.sim.set_command(command)
        except ValueError as error:
            self.get_logger().error(f'rejected joint command from {msg.source or "?"} '
                                    f'(tick {msg.control_tick}): {error}; keeping the last one',
                                    throttle_duration_sec=1.0)
            return
        self._last_command_sim_time = self.sim.time
        self._commanded = True
        if self._damping and not command.damping:
            self.get_logger().info('commands are back: leaving damping')
        self._damping = False
        if lock_step:
            self._advance()

    def _on_watchdog(self):
        waited = time.monotonic() - self._last_tick_wall
        timeout = self._live['command_timeout_s']
        if waited < timeout or not self._commanded:
            # (Before the first command ever, the controllers are still starting: waiting for
            # them is not a fault, and stepping an unactuated robot would drop it.)
            # A controller that started after this state went out never saw it: say it again
            # (same tick, so no double step), once per watchdog period.
            if waited > self._watchdog_period:
                self._publish_state(clear_counters=False)
            return
        self._timeouts += 1
        self.get_logger().warn(f'no command for tick {self.sim.tick} within {timeout:.2f} s of '
                               'wall time: advancing with the last command',
                               throttle_duration_sec=5.0)
        self._advance()

    def _on_free_run_tick(self):
        self._advance()

    def _advance(self):
        self._apply_no_command_damping()
        self.sim.step_tick()
        self._last_tick_wall = time.monotonic()
        self._publish_state()

    def _apply_no_command_damping(self):
        limit = self._live['no_command_damping_s']
        if not self._damping and self.sim.time - self._last_command_sim_time > limit:
            self.get_logger().warn(f'no joint command for {limit * 1e3:.0f} ms of sim time: '
                                   'joints in damping')
            self.sim.set_command(damping_command(self._live['damping_kd']))
            self._damping = True

    def _command_from_msg(self, msg):
        if msg.name and tuple(msg.name) != JOINT_NAMES:
            raise ValueError(f'joint names {list(msg.name)} differ from the joint order')
        if msg.mode == JointCommand.MODE_DAMPING:
            kd = np.asarray(msg.kd, dtype=float)
            if kd.shape != (NUM_JOINTS,) or not np.all(np.isfinite(kd)) or np.any(kd < 0):
                kd = np.full(NUM_JOINTS, self._live['damping_kd'])
            command = damping_command(0.0)
            command.kd = kd
            return command
        if msg.mode != JointCommand.MODE_TRACK:
            raise ValueError(f'unknown mode {msg.mode}')
        return JointCommandArrays(*(np.asarray(getattr(msg, f), dtype=float)
                                    for f in ('q_des', 'qd_des', 'tau_ff', 'kp', 'kd')))

    def _on_reset(self, request, response):
        try:
            if request.scene and (request.scene != self.sim.scene
                                  or request.scene_height != (self.sim.scene_height or 0.0)):
                self.sim.build(request.scene, request.scene_height or None)
            self.sim.reset(request.initial_pose or 'stand',
                           list(request.base_position) or None)
        except ValueError as error:
            response.success, response.message = False, str(error)
            return response
        self._last_command_sim_time = 0.0
        self._damping = False
        response.success = True
        response.message = f'reset to {self.sim.scene}, pose {request.initial_pose or "stand"}'
        self.get_logger().info(response.message)
        self._publish_state()
        return response

    def _on_push(self, request, response):
        impulse = [request.impulse.x, request.impulse.y, request.impulse.z]
        try:
            self.sim.apply_push(request.body or 'base', impulse, request.duration or 0.01)
        except ValueError as error:
            response.success, response.message = False, str(error)
            return response
        response.success = True
        response.message = f'TEST DISTURBANCE: impulse {impulse} N s on {request.body or "base"}'
        self.get_logger().warn(response.message)
        return response

    # ----------------------------------------------------------------- publishing
    def _publish_state(self, clear_counters=True):
        sim = self.sim
        stamp = stamp_of(sim.time)
        # /clock every round(control / clock rate) ticks (and on a reset or a repeat): the
        # controllers run on the states' own stamps, and every sim-time node decodes each
        # /clock sample in its executor, the WBIC's one on the lock-step's path.
        every = max(1, round(self._live['control_rate_hz'] / self._live['clock_rate_hz']))
        if sim.tick % every == 0 or not clear_counters or sim.tick == 0:
            self.clock_pub.publish(Clock(clock=stamp))
        state = robot_state_message(sim, stamp)
        self.state_pub.publish(state)

        joints = JointState()
        joints.header.stamp = stamp
        joints.name = list(JOINT_NAMES)
        # The very samples of the RobotState (its measured, possibly noisy, joint angles).
        joints.position = state.joint_position
        joints.velocity = state.joint_velocity
        joints.effort = sim.tau_applied.tolist()
        self.joint_state_pub.publish(joints)

        odom = Odometry()
        odom.header.stamp = stamp
        odom.header.frame_id = 'world'
        odom.child_frame_id = 'base'
        odom.pose.pose = state.base_pose
        # nav_msgs/Odometry's twist is in child_frame_id (the base frame).
        rotation = sim.base_rotation
        _fill_vector(odom.twist.twist.linear, rotation.T @ sim.base_linear_velocity_world)
        _fill_vector(odom.twist.twist.angular, rotation.T @ sim.base_angular_velocity_world)
        self.odom_pub.publish(odom)

        battery = BatteryState()
        battery.header.stamp = stamp
        battery.voltage = float(sim.bus_voltage)
        battery.current = float(sim.battery_power / max(sim.bus_voltage, 1e-6))
        battery.charge = math.nan
        battery.capacity = math.nan
        battery.design_capacity = 3.0
        battery.percentage = math.nan
        battery.power_supply_status = BatteryState.POWER_SUPPLY_STATUS_DISCHARGING
        # At the 50 % floor the pack is being pushed to damage: report it as such.
        battery.power_supply_health = (BatteryState.POWER_SUPPLY_HEALTH_DEAD
                                       if sim.bus_floor_active
                                       else BatteryState.POWER_SUPPLY_HEALTH_GOOD)
        battery.power_supply_technology = BatteryState.POWER_SUPPLY_TECHNOLOGY_LIPO
        battery.present = True
        self.battery_pub.publish(battery)

        actuator = actuator_state_message(sim, stamp)
        self.actuator_pub.publish(actuator)
        if clear_counters:
            sim.clear_step_counters()


def robot_state_message(sim, stamp=None):
    """The RobotState of a HumanoidSimulator now: what the controllers see (measured joint
    positions and contact flags, with the perturbation's noise and jitter when it is on)."""
    state = RobotState()
    state.header.stamp = stamp if stamp is not None else stamp_of(sim.time)
    state.header.frame_id = 'world'
    state.control_tick = sim.tick
    _fill_pose(state.base_pose, sim.base_position, sim.base_quaternion_wxyz)
    _fill_vector(state.base_twist.linear, sim.base_linear_velocity_world)
    _fill_vector(state.base_twist.angular, sim.base_angular_velocity_world)
    state.joint_name = list(JOINT_NAMES)
    state.joint_position = sim.measured_joint_positions().tolist()
    state.joint_velocity = sim.joint_velocities.tolist()
    state.foot_contact = [bool(c) for c in sim.measured_foot_contacts()]
    state.foot_normal_force = sim.foot_normal_forces.tolist()
    others = sim.non_foot_contacts()
    state.non_foot_contact = bool(others)
    state.non_foot_contact_bodies = others
    return state


def actuator_state_message(sim, stamp=None):
    """The ActuatorState of a HumanoidSimulator since its step counters were last cleared."""
    actuator = ActuatorState()
    actuator.header.stamp = stamp if stamp is not None else stamp_of(sim.time)
    actuator.bus_voltage = float(sim.bus_voltage)
    actuator.battery_power = float(sim.battery_power)
    actuator.bus_floor_active = bool(sim.bus_floor_active)
    # The interval the last physics step's clip used (its joint speed and bus voltage).
    tau_min, tau_max = sim.actuators.torque_limits(sim.clip_velocity, sim.clip_bus_voltage)
    actuator.tau_min = tau_min.tolist()
    actuator.tau_max = tau_max.tolist()
    actuator.tau_requested = sim.tau_requested.tolist()
    actuator.tau_applied = sim.tau_applied.tolist()
    actuator.saturated = [bool(s) for s in sim.saturated]
    actuator.saturated_steps = sim.saturated_steps.astype(int).tolist()
    actuator.physics_steps = int(sim.physics_steps)
    actuator.steps_any_saturated = int(sim.steps_any_saturated)
    return actuator


def _fill_pose(pose, position, quat_wxyz):
    pose.position.x, pose.position.y, pose.position.z = (float(v) for v in position)
    pose.orientation.w, pose.orientation.x, pose.orientation.y, pose.orientation.z = (
        float(v) for v in quat_wxyz)


def _fill_vector(vector, values):
    vector.x, vector.y, vector.z = (float(v) for v in values)


def main(args=None):
    graph.run_node(SimNode, args, executor_kind='events')


if __name__ == '__main__':
    main()
