"""WBIC node: answers every /robot_state with exactly one /joint_command of the same tick.

The control loop runs in the RobotState callback (no timer): the sim, in lock-step, advances
tick k only when the command for k has arrived. The rest (phase, plan, MPC solution) only
updates the controller's references. All the work is in humanoid_wbic.controller.
"""
import os

os.environ.setdefault('OPENBLAS_NUM_THREADS', '1')   # small matrices: threads only cost time

import time  # noqa: E402

import numpy as np  # noqa: E402
from rclpy.node import Node  # noqa: E402
from sensor_msgs.msg import BatteryState  # noqa: E402
from std_msgs.msg import Header  # noqa: E402

from humanoid_description import graph  # noqa: E402
from humanoid_description.model import load_pinocchio_model  # noqa: E402
from humanoid_description.parameters import ParameterSet  # noqa: E402
from humanoid_msgs.msg import (ControlPhase, JointCommand, MotionPlan,  # noqa: E402
                               MpcSolution, PlanAck, RobotState)
from humanoid_wbic.config import (NODE_ONLY_PARAMETERS, controller_config,  # noqa: E402
                                  parameter_specs)
from humanoid_wbic.controller import WbicController  # noqa: E402
from humanoid_description import phases as pm  # noqa: E402
from humanoid_description.phases import PHASE_NAMES  # noqa: E402
from humanoid_description.robot_state import robot_state_problem  # noqa: E402
from humanoid_wbic.messages import (command_to_msg, mpc_from_msg, plan_from_msg,  # noqa: E402
                                    state_from_msg)


def load_actuators(path=''):
    """The humanoid_actuators model (config/actuators.yaml): the reflected rotor inertia of
    the dynamics and the torque-speed limits of the QP's torque rows."""
    from humanoid_actuators import ActuatorModel, default_config_path
    return ActuatorModel.from_yaml(path or default_config_path())


class WbicNode(Node):
    def __init__(self):
        super().__init__('wbic_node')
        # config/wbic.yaml's values, each checked when set; a good change rebuilds the
        # controller's configuration from all the values (a refused one changes nothing).
        self.params = ParameterSet(self, 'wbic.yaml', parameter_specs(), derive=_config,
                                   apply=self._apply_config)
        actuators = load_actuators(self.params['actuator_config'])
        armature = np.asarray(actuators.reflected_inertia)
        self.controller = WbicController(load_pinocchio_model(armature=armature),
                                         self.params.derived, actuators)
        self._last_tick = None
        self._times = []
        self._last_reason = ''
        self._last_report = time.monotonic()
        stream, latched = graph.stream_qos(), graph.latched_qos()
        self.command_pub = self.create_publisher(JointCommand, graph.JOINT_COMMAND, stream)
        self.plan_ack_pub = self.create_publisher(PlanAck, graph.PLAN_ACK, latched)
        self.create_subscription(RobotState, graph.ROBOT_STATE, self._on_state, stream)
        self.create_subscription(ControlPhase, graph.CONTROL_PHASE, self._on_phase, latched)
        self.create_subscription(MotionPlan, graph.MOTION_PLAN, self._on_plan, latched)
        self.create_subscription(MpcSolution, graph.MPC_SOLUTION, self._on_mpc, stream)
        # The bus voltage from /battery: /actuator_state carries the same reading among six
        # joint arrays, and decoding those 500 times a second cost this process, which the
        # lock-step waits on, more than the voltage is worth.
        self.create_subscription(BatteryState, graph.BATTERY, self._on_battery, stream)
        self._heartbeat = None
        self.create_subscription(Header, graph.PHASE_MANAGER_HEARTBEAT, self._on_heartbeat,
                                 graph.latest_state_qos())
        self.get_logger().info(f'WBIC ready (armature {np.round(armature, 4).tolist()})')

    def _apply_config(self, config, values, changed):
        self.controller.configure(config)

    def _now(self):
        return self.get_clock().now().nanoseconds * 1e-9

    def _on_state(self, msg):
        start = time.perf_counter()
        try:
            state = state_from_msg(msg)
            if not robot_state_problem(msg):
                if self._last_tick is not None and msg.control_tick < self._last_tick:
                    # A sim reset: the references held from before it start again from the
                    # state.
                    self.controller.restart_references()
                self._last_tick = msg.control_tick
        except (ValueError, TypeError, AttributeError) as error:
            command = self.controller.damping(f'malformed robot state: {error}')
        else:
            # The control time is the state's own (the lock-step's tick), as in
            # scripts/dev/closed_loop.py: /clock is another topic and its sample of this tick may
            # be dispatched after the state. A clock ahead of the state (a backlog in
            # free-run) still reads as a stale state.
            command = self.controller.compute(state, max(self._now(), state.stamp))
            silent = self._phase_manager_silence(state.stamp)
            if silent:
                command = self.controller.damping(silent, state)
        computed = time.perf_counter()
        self.command_pub.publish(command_to_msg(command, msg.control_tick, msg.header.stamp))
        # The publish is timed apart: it wakes the sim, which may run before it returns.
        self._times.append((computed - start, time.perf_counter() - computed))
        if command.reason != self._last_reason:
            if command.reason:
                self.get_logger().error(f'damping (tick {msg.control_tick}): {command.reason}')
            self._last_reason = command.reason
        if time.monotonic() - self._last_report > 10.0 and self._times:
            ms, publish = (1e3 * np.array(self._times)).T
            self.get_logger().info(f'{ms.size} ticks: compute median {np.median(ms):.2f} ms, '
                                   f'p99 {np.percentile(ms, 99):.2f} ms, '
                                   f'max {ms.max():.2f} ms; publish median '
                                   f'{np.median(publish):.2f} ms')
            self._times = []
            self._last_report = time.monotonic()

    def _phase_manager_silence(self, now):
        """'' while the phase manager is heard from, or in STAND, FALLEN and DAMPING (they
        need no switch); else why the motion is damped."""
        if self.controller.phase not in (pm.TAKEOFF, pm.FLIGHT, pm.LANDING):
            return ''
        timeout = self.params['phase_manager_timeout_s']
        if self._heartbeat is not None and now - self._heartbeat <= timeout:
            return ''
        # The last stamp heard is in the reason: a kill can cut a heartbeat's fan-out, so
        # another listener cannot know which heartbeat this node heard last.
        last = 'none' if self._heartbeat is None else f'{self._heartbeat:.3f} s'
        return (f'no phase manager heartbeat for {timeout:.2f} s of sim time in '
                f'{pm.PHASE_NAMES[self.controller.phase]} (last heard: {last})')

    def _on_heartbeat(self, msg):
        self._heartbeat = msg.stamp.sec + 1e-9 * msg.stamp.nanosec

    def _on_battery(self, msg):
        stamp = msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec
        self.controller.set_bus_voltage(msg.voltage, stamp)

    def _on_phase(self, msg):
        if msg.phase not in PHASES or not np.isfinite(msg.phase_start_time):
            self.get_logger().error(f'ignoring a malformed control phase: phase {msg.phase}, '
                                    f'start {msg.phase_start_time}')
            return
        self.controller.set_phase(msg.phase, msg.phase_start_time, msg.motion)

    def _on_plan(self, msg):
        # The receipt tells the phase manager this plan is held before it starts a take-off
        # on it (the plan, the graph's largest message, can arrive after a later phase).
        reason = ''
        try:
            self.controller.set_plan(plan_from_msg(msg))
        except (ValueError, TypeError) as error:
            reason = f'malformed motion plan: {error}'
            self.get_logger().error(f'ignoring a {reason}')
        self.plan_ack_pub.publish(graph.plan_ack_message(
            self.get_name(), msg, self.get_clock().now().to_msg(), reason))

    def _on_mpc(self, msg):
        try:
            self.controller.set_mpc(mpc_from_msg(msg))
        except (ValueError, TypeError) as error:
            self.get_logger().error(f'ignoring a malformed MPC solution: {error}')


PHASES = tuple(range(len(PHASE_NAMES)))


def _config(values):
    return controller_config({name: value for name, value in values.items()
                              if name not in NODE_ONLY_PARAMETERS})


def main(args=None):
    graph.run_node(WbicNode, args, executor_kind='events')


if __name__ == '__main__':
    main()
