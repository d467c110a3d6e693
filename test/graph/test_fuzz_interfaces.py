"""Fuzz of the whole interface surface of a running graph (all nodes, standing robot).

Every parameter of every node, every field of the services and of the action goal, and the
fields of every subscribed topic get boundary, NaN, inf, wrong-length and wrong-type values.
Each case must be refused (a parameter: refused and its value unchanged; a request: success
false with a message; a goal: not STOOD; a topic: the robot goes on standing in STAND).
Afterwards the robot stands, every node is alive, and the recording opens and holds every
message (the probe's own and the states it saw). Valid requests that would move the robot (a
plan solve, a goal, a reset, a push) are not sent: they are the other graph tests'.

/clock is not fuzzed: it is the sim's authority over time (a node's time jumps to what it
says, as rclpy's time source does), so a forged clock is a forged sim, not a bad input.
"""
import math
import os
import time

import numpy as np
import pytest
import rclpy
from graph_harness import domain_id_for, process_group_alive, running_graph, spin_until
from humanoid_msgs.action import ExecuteMotion
from humanoid_msgs.msg import (ControlPhase, JointCommand, MotionPlan, MpcSolution, PlanAck,
                               PlanKnot, RobotState)
from humanoid_msgs.srv import ApplyPush, PlanMotion, ResetSim
from rcl_interfaces.msg import Parameter as ParameterMsg
from rcl_interfaces.srv import GetParameters, SetParameters
from rclpy.action import ActionClient
from rclpy.node import Node
from rclpy.parameter import Parameter
from sensor_msgs.msg import BatteryState
from std_srvs.srv import Trigger

from humanoid_description import graph
from humanoid_description.joints import JOINT_NAMES, NUM_CONTACTS, NUM_JOINTS
from humanoid_description.parameters import ParameterCheck, yaml_parameters

DOMAIN = domain_id_for('fuzz')
NAN, INF = float('nan'), float('inf')
NODES = ['recorder', 'sim', 'planner', 'mpc', 'wbic', 'phase_manager']
FUZZ = 'fuzz'                     # source / frame_id of the probe's own messages


def node_checks():
    """{node name: ParameterCheck} of every node of the graph (specs + yaml values)."""
    from humanoid_mpc.mpc_node import parameter_specs as mpc
    from humanoid_planner.planner_node import parameter_specs as planner
    from humanoid_recording.recorder_node import parameter_specs as recorder
    from humanoid_sim.sim_node import parameter_specs as sim
    from humanoid_wbic.config import parameter_specs as wbic
    from humanoid_executive.phase_manager_node import parameter_specs as phase_manager
    specs = {'sim_node': ('sim.yaml', sim()), 'planner_node': ('planner.yaml', planner()),
             'mpc_node': ('mpc.yaml', mpc()), 'wbic_node': ('wbic.yaml', wbic()),
             'phase_manager_node': ('phase_manager.yaml', phase_manager()),
             'recorder_node': ('recording.yaml', recorder())}
    return {node: ParameterCheck(yaml_parameters(file_name, node), spec)
            for node, (file_name, spec) in specs.items()}


def bad_values(check, name):
    """The bad values of one parameter: boundary, NaN, inf, wrong length, wrong type."""
    spec, kind = check.specs[name], check.kinds[name]
    default = check.defaults[name]
    if spec.read_only:
        # Any change of a start-only parameter, of the right type or not.
        if kind == 'float':
            return [default + 0.01, NAN]
        if kind == 'int':
            return [default + 1]
        if kind == 'bool':
            return [not default]
        if kind == 'str':
            return [default + 'x']
        return [['x']]
    values = []
    if kind in ('float', 'int'):
        step = 1 if kind == 'int' else max(1e-3, 0.01 * abs(spec.high or spec.low or 1.0))
        if spec.low is not None:
            values.append(spec.low if spec.open_low else spec.low - step)
        if spec.high is not None:
            values.append(spec.high + step)
        values += [NAN, INF, -INF, 'text'] if kind == 'float' else [1.5, 'text']
        values.append([default, default])
    elif kind == 'bool':
        values += [1, 'true']
    elif kind == 'str':
        values += [3.0]
        if spec.choices is not None:
            values.append('no_such_' + name)
    elif kind == 'float[]':
        n = spec.length or max(1, len(default))
        values += [[NAN] * n, [INF] * n, 1.0, ['text'] * n]
        if spec.length is not None:
            values += [[default[0]] * (n - 1), [default[0]] * (n + 1)]
        if spec.low is not None:
            values.append([spec.low - 1.0] * n)
        if spec.high is not None:
            values.append([spec.high * 10.0 + 1.0] * n)
    elif kind == 'str[]':
        values += [[1.0, 2.0], 'text']
        if spec.choices is not None:
            values.append(['no_such_task'])
    return values


class Probe:
    def __init__(self, node):
        self.node = node
        self.states, self.phases, self.real_ticks = [], [], set()
        node.create_subscription(RobotState, graph.ROBOT_STATE, self._on_state,
                                 graph.stream_qos())
        node.create_subscription(ControlPhase, graph.CONTROL_PHASE, self._on_phase,
                                 graph.latched_qos())
        self.tried = self.passed = 0
        self.failures = []
        self.published = {}

    def _on_state(self, msg):
        if msg.header.frame_id != FUZZ:
            self.states.append(msg)
            self.real_ticks.add((msg.control_tick, msg.header.stamp.sec,
                                 msg.header.stamp.nanosec))

    def _on_phase(self, msg):
        if msg.cause != FUZZ:
            self.phases.append(msg)

    def case(self, ok, what):
        self.tried += 1
        if ok:
            self.passed += 1
        else:
            self.failures.append(what)

    def call(self, client, request, timeout=30.0):
        assert client.wait_for_service(timeout_sec=60.0), f'no {client.srv_name}'
        future = client.call_async(request)
        if not spin_until(self.node, future.done, timeout):
            return None
        return future.result()

    def spin(self, seconds):
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            rclpy.spin_once(self.node, timeout_sec=0.02)

    def standing(self):
        state = self.states[-1]
        o = state.base_pose.orientation
        tilt = math.acos(max(-1.0, min(1.0, 1.0 - 2.0 * (o.x ** 2 + o.y ** 2))))
        phase = self.phases[-1].phase if self.phases else ControlPhase.STAND
        return 0.5 < state.base_pose.position.z < 0.7 and tilt < 0.2 and \
            phase == ControlPhase.STAND

    def stands_on(self, ticks=25, timeout=20.0):
        """The sim advanced `ticks` more ticks and the robot stands in STAND."""
        count = len(self.states)
        advanced = spin_until(self.node, lambda: len(self.states) > count + ticks, timeout)
        return advanced and self.standing()


def fuzz_parameters(probe, checks):
    node = probe.node
    for node_name, check in checks.items():
        setter = node.create_client(SetParameters, f'/{node_name}/set_parameters')
        getter = node.create_client(GetParameters, f'/{node_name}/get_parameters')
        names = sorted(check.specs)
        before = probe.call(getter, GetParameters.Request(names=names)).values
        cases = [(name, value) for name in names for value in bad_values(check, name)]
        request = SetParameters.Request(parameters=[
            Parameter(name, value=value).to_parameter_msg() for name, value in cases])
        results = probe.call(setter, request, timeout=60.0).results
        assert len(results) == len(cases)
        for (name, value), result in zip(cases, results):
            probe.case(not result.successful and result.reason,
                       f'{node_name} {name} := {value!r} accepted')
        after = probe.call(getter, GetParameters.Request(names=names)).values
        changed = [n for n, a, b in zip(names, before, after) if a != b]
        probe.case(not changed, f'{node_name}: refused changes changed {changed}')
        if changed:      # put them back, so the rest of the run is the tuned robot's
            probe.call(setter, SetParameters.Request(parameters=[
                Parameter(n, value=check.defaults[n]).to_parameter_msg() for n in changed]))
        # A good change still works: every live parameter set to its present value at once.
        live = [n for n in names if not check.specs[n].read_only]
        if live:
            present = dict(zip(names, after))
            request = SetParameters.Request(parameters=[ParameterMsg(name=n, value=present[n])
                                                        for n in live])
            results = probe.call(setter, request, timeout=60.0).results
            probe.case(all(r.successful for r in results),
                       f'{node_name}: a good set refused: '
                       f'{[r.reason for r in results if not r.successful][:3]}')
        probe.case(probe.stands_on(), f'after the {node_name} parameters the robot does not '
                                      'stand')


def fuzz_services(probe):
    node = probe.node
    plan = node.create_client(PlanMotion, graph.PLAN_MOTION_SERVICE)
    plans = [PlanMotion.Request(motion=''), PlanMotion.Request(motion='no_such_motion'),
             PlanMotion.Request(motion='backflip', mode='no_such_mode')]
    for names, values in ((['distance'], []), ([], [0.4]), (['distance'], [NAN]),
                          (['distance'], [INF]), (['distance'], [-INF]), (['distance'], [1e9]),
                          (['distance'], [-1e9]), (['no_such_parameter'], [0.4]),
                          (['distance', 'distance'], [0.3, 0.4])):
        plans.append(PlanMotion.Request(motion='forward_jump', parameter_names=names,
                                        parameter_values=values))
    for limit in (NAN, INF, -1.0, 1e9, -INF):
        plans.append(PlanMotion.Request(motion='forward_jump', time_limit_s=limit))
    for request in plans:
        answer = probe.call(plan, request)
        probe.case(answer is not None and not answer.success and answer.message,
                   f'/plan_motion {request.motion!r} {list(request.parameter_names)} '
                   f'{list(request.parameter_values)} {request.time_limit_s} accepted')
    reset = node.create_client(ResetSim, graph.RESET_SERVICE)
    resets = [ResetSim.Request(scene='no_such_scene'), ResetSim.Request(initial_pose='lying'),
              ResetSim.Request(scene='platform', scene_height=NAN),
              ResetSim.Request(scene='platform', scene_height=INF),
              ResetSim.Request(scene='platform', scene_height=-0.2),
              ResetSim.Request(scene='table', scene_height=5.0)]
    for position in ([0.0, 0.0], [0.0, 0.0, 0.6, 0.0], [NAN, 0.0, 0.6], [0.0, INF, 0.6],
                     [0.0, 0.0, -1.0], [0.0, 0.0, 0.2], [0.0, 0.0, 50.0], [1e6, 0.0, 0.6]):
        resets.append(ResetSim.Request(base_position=position))
    for request in resets:
        answer = probe.call(reset, request)
        probe.case(answer is not None and not answer.success and answer.message,
                   f'/sim/reset {request.scene!r} {request.scene_height} '
                   f'{request.initial_pose!r} {list(request.base_position)} accepted')
    push = node.create_client(ApplyPush, graph.PUSH_SERVICE)
    pushes = []
    for impulse in ((NAN, 0.0, 0.0), (0.0, INF, 0.0), (0.0, 0.0, -INF), (1e6, 0.0, 0.0),
                    (0.0, 0.0, 1e3), (-200.0, 0.0, 0.0)):
        request = ApplyPush.Request(body='base', duration=0.01)
        request.impulse.x, request.impulse.y, request.impulse.z = impulse
        pushes.append(request)
    for body, duration in (('no_such_body', 0.01), ('world', 0.01), ('base', -0.01),
                           ('base', NAN), ('base', INF), ('base', 5.0)):
        request = ApplyPush.Request(body=body, duration=duration)
        request.impulse.y = 1.0
        pushes.append(request)
    for request in pushes:
        answer = probe.call(push, request)
        probe.case(answer is not None and not answer.success and answer.message,
                   f'/sim/apply_push_disturbance {request.body!r} {request.impulse} '
                   f'{request.duration} accepted')
    # The phase manager's reset has no fields: it answers, and in STAND changes nothing.
    answer = probe.call(node.create_client(Trigger, '/phase_manager_node/reset'),
                        Trigger.Request())
    probe.case(answer is not None, '/phase_manager_node/reset did not answer')
    probe.case(probe.stands_on(), 'after the services the robot does not stand')


def fuzz_goals(probe):
    client = ActionClient(probe.node, ExecuteMotion, graph.EXECUTE_MOTION_ACTION)
    assert spin_until(probe.node, client.server_is_ready, 60.0)
    goals = [ExecuteMotion.Goal(motion=''), ExecuteMotion.Goal(motion='no_such_motion'),
             ExecuteMotion.Goal(motion='backflip', mode='no_such_mode')]
    for names, values in ((['distance'], []), ([], [0.4]), (['distance'], [NAN]),
                          (['distance'], [INF]), (['distance'], [1e9]),
                          (['no_such_parameter'], [0.4])):
        goals.append(ExecuteMotion.Goal(motion='forward_jump', parameter_names=names,
                                        parameter_values=values))
    for goal in goals:
        sent = client.send_goal_async(goal)
        ok = spin_until(probe.node, sent.done, 30.0)
        handle = sent.result() if ok else None
        outcome = None
        if handle is not None and handle.accepted:
            result = handle.get_result_async()
            if spin_until(probe.node, result.done, 60.0):
                outcome = result.result().result
            ok = outcome is not None and not outcome.success and \
                outcome.outcome == 'PLAN_FAILED' and outcome.message
        probe.case(ok, f'goal {goal.motion!r} {list(goal.parameter_names)} '
                       f'{list(goal.parameter_values)}: {outcome}')
    client.destroy()
    probe.case(probe.stands_on(), 'after the goals the robot does not stand')


def spoof_states(tick):
    """Malformed RobotStates (a tick far ahead, so no answer to them reaches the sim)."""
    def base(**changes):
        msg = RobotState()
        msg.header.frame_id = FUZZ
        msg.control_tick = tick
        msg.base_pose.position.z = 0.6
        msg.base_pose.orientation.w = 1.0
        msg.joint_name = list(JOINT_NAMES)
        msg.joint_position = [0.0] * NUM_JOINTS
        msg.joint_velocity = [0.0] * NUM_JOINTS
        msg.foot_contact = [True] * NUM_CONTACTS
        msg.foot_normal_force = [50.0] * NUM_CONTACTS
        for name, value in changes.items():
            if name in ('x', 'z'):
                setattr(msg.base_pose.position, name, value)
            elif name == 'qw':
                msg.base_pose.orientation.w = value
            elif name == 'vx':
                msg.base_twist.linear.x = value
            else:
                setattr(msg, name, value)
        return msg
    return [base(z=NAN), base(x=INF), base(vx=-INF), base(qw=0.0), base(qw=NAN),
            base(joint_position=[NAN] * NUM_JOINTS), base(joint_velocity=[INF] * NUM_JOINTS),
            base(joint_position=[0.0] * (NUM_JOINTS - 1)), base(joint_velocity=[0.0] * 40),
            base(foot_normal_force=[NAN] * NUM_CONTACTS), base(joint_name=['x'] * NUM_JOINTS)]
    # (foot_contact and foot_normal_force are fixed [4] arrays: no other length reaches the
    # wire.)


def bad_commands(tick):
    def command(**changes):
        msg = JointCommand()
        msg.control_tick = tick
        msg.source = FUZZ
        msg.name = list(JOINT_NAMES)
        for field in ('q_des', 'qd_des', 'tau_ff', 'kp', 'kd'):
            setattr(msg, field, [0.0] * NUM_JOINTS)
        for name, value in changes.items():
            setattr(msg, name, value)
        return msg
    return [command(q_des=[NAN] * NUM_JOINTS), command(tau_ff=[INF] * NUM_JOINTS),
            command(qd_des=[-INF] * NUM_JOINTS), command(kp=[-1.0] * NUM_JOINTS),
            command(kd=[NAN] * NUM_JOINTS), command(kp=[0.0] * (NUM_JOINTS - 1)),
            command(tau_ff=[0.0] * 30), command(q_des=[]), command(mode=7),
            command(name=list(reversed(JOINT_NAMES))), command(name=['x'])]


def bad_plans():
    empty = MotionPlan(motion='backflip')
    short = MotionPlan(motion='backflip')
    short.knots = [PlanKnot(time=0.0, joint_position=[0.0] * 3, joint_velocity=[0.0] * 3)]
    nan = MotionPlan(motion='backflip')
    nan.knots = [PlanKnot(time=NAN, joint_position=[NAN] * NUM_JOINTS,
                          joint_velocity=[0.0] * NUM_JOINTS)]
    nan.landing_base_orientation.w = NAN
    for plan in (empty, short, nan):
        plan.header.frame_id = FUZZ
    return [empty, short, nan]


def bad_solutions(tick):
    msgs = []
    for horizon, forces in ((15, [NAN] * 15 * 12), (15, [0.0] * 5), (0, []),
                            (2 ** 31, [1.0] * 12)):
        msg = MpcSolution(control_tick=tick, horizon=horizon, success=True, dt=0.1)
        msg.header.frame_id = FUZZ
        msg.contact_mask = [True] * NUM_CONTACTS
        msg.contact_force = forces
        msgs.append(msg)
    msg = MpcSolution(control_tick=tick, horizon=15, success=True, dt=NAN)
    msg.header.frame_id = FUZZ
    msg.contact_force = [0.0] * 15 * 12
    msgs.append(msg)
    return msgs


def fuzz_topics(probe):
    node = probe.node
    stream, latched = graph.stream_qos(), graph.latched_qos()
    publishers = {topic: node.create_publisher(kind, topic, qos) for topic, kind, qos in (
        (graph.JOINT_COMMAND, JointCommand, stream), (graph.ROBOT_STATE, RobotState, stream),
        (graph.CONTROL_PHASE, ControlPhase, latched), (graph.MOTION_PLAN, MotionPlan, latched),
        (graph.MPC_SOLUTION, MpcSolution, stream), (graph.PLAN_ACK, PlanAck, latched),
        (graph.BATTERY, BatteryState, stream))}
    probe.spin(2.0)      # discovery

    def send(topic, msg, what):
        publishers[topic].publish(msg)
        probe.published[topic] = probe.published.get(topic, 0) + 1
        probe.case(probe.stands_on(ticks=15), f'{topic} {what}: the robot does not stand')

    for i, msg in enumerate(bad_commands(probe.states[-1].control_tick)):
        msg.control_tick = probe.states[-1].control_tick      # the tick the sim waits on
        send(graph.JOINT_COMMAND, msg, f'bad command {i}')
    for i, msg in enumerate(spoof_states(probe.states[-1].control_tick + 10 ** 9)):
        send(graph.ROBOT_STATE, msg, f'malformed state {i}')
    for phase, start in ((99, 0.0), (ControlPhase.FLIGHT + 200, 1.0),
                         (ControlPhase.STAND, NAN), (ControlPhase.STAND, INF)):
        msg = ControlPhase(phase=phase, phase_start_time=start, cause=FUZZ)
        msg.header.frame_id = FUZZ
        send(graph.CONTROL_PHASE, msg, f'phase {phase} start {start}')
    for i, msg in enumerate(bad_plans()):
        send(graph.MOTION_PLAN, msg, f'bad plan {i}')
    for i, msg in enumerate(bad_solutions(probe.states[-1].control_tick)):
        send(graph.MPC_SOLUTION, msg, f'bad MPC solution {i}')
    for node_name in ('', 'wbic_node', 'x' * 1000):
        msg = PlanAck(node=node_name, accepted=True, motion='no_such_motion')
        msg.header.frame_id = FUZZ
        send(graph.PLAN_ACK, msg, f'ack of {node_name[:10]!r}')
    for voltage in (NAN, INF, -INF, -60.0, 0.0):
        msg = BatteryState(voltage=voltage)
        msg.header.frame_id = FUZZ
        send(graph.BATTERY, msg, f'battery {voltage}')
    for publisher in publishers.values():
        node.destroy_publisher(publisher)


@pytest.fixture(scope='module')
def probe_node():
    os.environ['ROS_DOMAIN_ID'] = str(DOMAIN)
    rclpy.init()
    node = Node('fuzz_probe')
    yield node
    node.destroy_node()
    rclpy.shutdown()


def test_fuzz_every_interface_of_the_running_graph(probe_node, tmp_path):
    probe = Probe(probe_node)
    checks = node_checks()
    with running_graph(tmp_path, NODES, DOMAIN) as process:
        assert spin_until(probe_node, lambda: probe.states and
                          probe.states[-1].header.stamp.sec >= 2, 180.0), 'no standing graph'
        assert spin_until(probe_node, lambda: {n for n in checks} <=
                          set(probe_node.get_node_names()), 60.0), probe_node.get_node_names()
        assert probe.stands_on(), 'the robot does not stand before the fuzz'
        window_start = probe.states[-1].header.stamp.sec
        start = time.monotonic()
        fuzz_parameters(probe, checks)
        fuzz_services(probe)
        fuzz_goals(probe)
        fuzz_topics(probe)
        probe.spin(1.0)
        elapsed = time.monotonic() - start
        # Afterwards: the robot stands, every node is alive.
        probe.case(probe.stands_on(ticks=100, timeout=60.0), 'the robot does not stand at the '
                                                             'end')
        alive = set(probe_node.get_node_names())
        probe.case({n for n in checks} <= alive, f'nodes gone: {set(checks) - alive}')
        probe.case(process.poll() is None and process_group_alive(process.pid),
                   'start.sh exited')
        window_end = probe.states[-1].header.stamp.sec
    # The recording (closed by the graph's stop) opens and holds every message.
    from humanoid_recording.bag_reader import Bag, read_bag
    bag_dir = tmp_path / 'bag'
    bag = Bag(bag_dir)
    missing = {graph.ROBOT_STATE, graph.JOINT_COMMAND, graph.CONTROL_PHASE} - set(bag.topics)
    probe.case(not missing, f'bag lacks {missing}')
    series = read_bag(bag_dir, topics=[t for t in probe.published if t in bag.topics] +
                      [graph.ROBOT_STATE])
    for topic, count in probe.published.items():
        held = 0
        if topic in series:
            for msg in series[topic].messages:
                source = getattr(msg, 'source', None)
                frame = getattr(getattr(msg, 'header', None), 'frame_id', None)
                held += FUZZ in (source, frame) or getattr(msg, 'cause', '') == FUZZ
        probe.case(held == count, f'bag holds {held} of the {count} fuzz messages on {topic}')
    recorded = {(m.control_tick, m.header.stamp.sec, m.header.stamp.nanosec)
                for m in series[graph.ROBOT_STATE].messages if m.header.frame_id != FUZZ}
    seen = {t for t in probe.real_ticks if window_start <= t[1] <= window_end}
    probe.case(seen and seen <= recorded,
               f'bag lacks {len(seen - recorded)} of the {len(seen)} states the probe saw')
    print(f'fuzz: {probe.tried} cases tried, {probe.passed} passed, in {elapsed:.0f} s')
    assert not probe.failures, '\n'.join(probe.failures[:40])
    assert np.isfinite(elapsed)
