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
from rclpy.node import Node
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import BatteryState, JointState

from humanoid_actuators import ActuatorModel, Battery, default_config_path
from humanoid_description import graph
from humanoid_description.joints import JOINT_NAMES, NUM_JOINTS
from humanoid_description.model import SCENES, scene_surface_height
from humanoid_description.parameters import ParameterSet, Spec
from humanoid_description.poses import POSE_LEG_FLEXION
from humanoid_sim.side_streams import SideStreamPublisher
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
        # config/sim.yaml's values, each checked when set; the model's are read at start only.
        self.params = ParameterSet(self, 'sim.yaml', parameter_specs(), derive=check_rates,
                                   apply=self._apply_parameters)
        p = dict(self.params.values)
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

        # The RobotState of a tick, built once and filled again on every publish (every field
        # that is set is set each time; a message costs 10-60 us to construct in rclpy); the
        # side streams' sets are pooled the same way (side_streams).
        self._state_message = RobotState()
        stream = graph.stream_qos()
        self.clock_pub = self.create_publisher(Clock, graph.CLOCK, graph.clock_qos())
        self.state_pub = self.create_publisher(RobotState, graph.ROBOT_STATE, stream)
        self.joint_state_pub = self.create_publisher(JointState, graph.JOINT_STATES, stream)
        self.odom_pub = self.create_publisher(Odometry, graph.ODOM, stream)
        self.battery_pub = self.create_publisher(BatteryState, graph.BATTERY, stream)
        self.actuator_pub = self.create_publisher(ActuatorState, graph.ACTUATOR_STATE, stream)
        self._side_streams = SideStreamPublisher(
            {'joints': self.joint_state_pub, 'odom': self.odom_pub, 'battery': self.battery_pub,
             'actuator': self.actuator_pub},
            lambda: dict(joints=JointState(), odom=Odometry(), battery=BatteryState(),
                         actuator=ActuatorState()),
            self._on_side_stream_error)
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

    def destroy_node(self):
        # The ticks published so far go out before the publishers do.
        self._side_streams.close()
        super().destroy_node()

    # ----------------------------------------------------------------- parameters
    def _apply_parameters(self, derived, values, changed):
        self._live.update(values)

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
        # Everything is checked before anything is done: a refused reset leaves the
        # simulation (and /clock) as it was.
        try:
            scene, height, pose, position = self._checked_reset(request)
        except ValueError as error:
            response.success, response.message = False, f'reset refused: {error}'
            self.get_logger().warn(response.message)
            return response
        if scene != self.sim.scene or height != self.sim.scene_height:
            self.sim.build(scene, height)
        self.sim.reset(pose, position)
        self._last_command_sim_time = 0.0
        self._damping = False
        response.success = True
        response.message = f'reset to {self.sim.scene}, pose {request.initial_pose or "stand"}'
        self.get_logger().info(response.message)
        self._publish_state()
        return response

    def _checked_reset(self, request):
        """(scene, scene height, pose, base position) of a ResetSim request, checked."""
        scene = request.scene or self.sim.scene
        if scene not in SCENES:
            raise ValueError(f'scene must be one of {SCENES}, not {request.scene!r}')
        height = self.sim.scene_height
        if request.scene:
            if not math.isfinite(request.scene_height):
                raise ValueError(f'scene_height must be finite, not {request.scene_height}')
            height = request.scene_height or None
            scene_surface_height(scene, height)     # the scene's own range (ValueError)
        pose = request.initial_pose or 'stand'
        if pose not in POSE_LEG_FLEXION:
            raise ValueError(f'initial_pose must be one of {tuple(POSE_LEG_FLEXION)}, not '
                             f'{pose!r}')
        position = list(request.base_position) or None
        self.sim.start_position(pose, position, scene, height)
        return scene, height, pose, position

    def _on_push(self, request, response):
        impulse = [request.impulse.x, request.impulse.y, request.impulse.z]
        try:
            self.sim.apply_push(request.body or 'base', impulse, request.duration or 0.01)
        except ValueError as error:
            response.success, response.message = False, f'push refused: {error}'
            self.get_logger().warn(response.message)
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
        state = robot_state_message(sim, stamp, self._state_message)
        self.state_pub.publish(state)

        # The side streams: filled here, in the tick's state, published by their thread.
        messages = self._side_streams.take()
        joints = messages['joints']
        joints.header.stamp = stamp
        joints.name = list(JOINT_NAMES)
        # The very samples of the RobotState (its measured, possibly noisy, joint angles).
        joints.position = state.joint_position
        joints.velocity = state.joint_velocity
        joints.effort = sim.tau_applied.tolist()

        odom = messages['odom']
        odom.header.stamp = stamp
        odom.header.frame_id = 'world'
        odom.child_frame_id = 'base'
        # Its own copy: the state's pose is refilled next tick, maybe before this goes out.
        _fill_pose(odom.pose.pose, sim.base_position, sim.base_quaternion_wxyz)
        # nav_msgs/Odometry's twist is in child_frame_id (the base frame).
        rotation = sim.base_rotation
        _fill_vector(odom.twist.twist.linear, rotation.T @ sim.base_linear_velocity_world)
        _fill_vector(odom.twist.twist.angular, rotation.T @ sim.base_angular_velocity_world)

        battery = messages['battery']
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

        actuator_state_message(sim, stamp, messages['actuator'])
        self._side_streams.publish(messages)
        if clear_counters:
            sim.clear_step_counters()

    def _on_side_stream_error(self, error):
        self.get_logger().error(f'side stream publish failed: {error}',
                                throttle_duration_sec=1.0)


def parameter_specs():
    """The Spec of every sim_node parameter (config/sim.yaml holds the values)."""
    fixed = {'read_only': True}
    return {
        'scene': Spec('scene of the start (a reset may change it)', choices=SCENES, **fixed),
        # 0.6 m: the scenes' own bound (humanoid_description.model.scene_surface_height).
        'scene_height': Spec("box height of the platform or table scene, m (0 = the scene's "
                             'default)', 0.0, 0.6, **fixed),
        'initial_pose': Spec('pose of the start', choices=tuple(POSE_LEG_FLEXION), **fixed),
        # 1 kHz: the simulator's floor; 10 kHz: ten times it, more buys nothing at 500 Hz.
        'physics_rate_hz': Spec('MuJoCo step rate, Hz', 1000.0, 10000.0, **fixed),
        'control_rate_hz': Spec('control tick rate, Hz (divides the physics rate)', 1.0, 1000.0,
                                **fixed),
        'clock_rate_hz': Spec('rate of /clock, Hz (at most one per tick)', 1.0, 1000.0),
        'lock_step': Spec('advance a tick when its command arrives (else free-run)', **fixed),
        # 10 s of wall time: a controller silent that long is dead, not slow.
        'command_timeout_s': Spec("wall s to wait for a tick's command before advancing", 0.0,
                                  10.0, open_low=True),
        'real_time_factor': Spec('speed of the free-running mode', 0.0, 100.0, open_low=True,
                                 **fixed),
        'no_command_damping_s': Spec('sim s without a command before the joints are damped',
                                     0.0, 10.0, open_low=True),
        # 50 N m s/rad: the WBIC's largest joint kd bound (humanoid_wbic.config).
        'damping_kd': Spec('joint damping of the damping mode, N m s/rad', 0.0, 50.0),
        'actuator_config': Spec("actuator model file ('' = config/actuators.yaml)", **fixed),
        'actuator_plugin': Spec('clip torques to the actuator/battery model', **fixed),
        # 2: above any rubber-on-floor friction; > 0: MuJoCo needs a cone.
        'ground_friction': Spec('Coulomb friction of every surface', 0.0, 2.0, open_low=True,
                                **fixed),
        'seed': Spec('seed of the perturbations and the sensor noise', 0, 2 ** 31 - 1, **fixed),
        'perturb': Spec('perturb masses, friction and sensors', **fixed),
        'perturb_mass_scale': Spec('link masses x U(1 - s, 1 + s)', 0.0, 0.5, **fixed),
        'perturb_friction_min': Spec('lowest perturbed friction', 0.0, 2.0, open_low=True,
                                     **fixed),
        'perturb_friction_max': Spec('highest perturbed friction', 0.0, 2.0, open_low=True,
                                     **fixed),
        # 0.1 rad: ten times the encoder noise a perturbed trial uses (0.002).
        'perturb_joint_noise': Spec('rad std on published joint angles', 0.0, 0.1, **fixed),
        # 0.1 s: 50 ticks, longer than a landing's impact.
        'perturb_contact_jitter_s': Spec('s of the contact flags\' random delay', 0.0, 0.1,
                                         **fixed),
    }


def check_rates(values):
    """The sim parameters' cross checks (ValueError naming the parameter)."""
    steps = values['physics_rate_hz'] / values['control_rate_hz']
    if abs(steps - round(steps)) > 1e-9 or round(steps) < 1:
        raise ValueError(f'physics_rate_hz {values["physics_rate_hz"]} must be an integer '
                         f'multiple of control_rate_hz {values["control_rate_hz"]}')
    if values['perturb_friction_min'] > values['perturb_friction_max']:
        raise ValueError('perturb_friction_min must be <= perturb_friction_max')
    return values


def robot_state_message(sim, stamp=None, state=None):
    """The RobotState of a HumanoidSimulator now: what the controllers see (measured joint
    positions and contact flags, with the perturbation's noise and jitter when it is on).
    state: a RobotState to fill (every field is set), else a new one."""
    state = RobotState() if state is None else state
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


def actuator_state_message(sim, stamp=None, actuator=None):
    """The ActuatorState of a HumanoidSimulator since its step counters were last cleared.
    actuator: an ActuatorState to fill (every field is set), else a new one."""
    actuator = ActuatorState() if actuator is None else actuator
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
