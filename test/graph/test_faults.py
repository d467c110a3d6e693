"""Faults: each node killed (SIGKILL) in a vertical jump's flight or landing, in turn.

The others notice within a bound, stated per node in sim time (or in wall time where sim time
stops with the sim), the robot is damped where a controller is lost, the recorder's bag stays
readable, and afterwards scripts/run_motion.sh works. Two graphs on one host (two domain ids)
never see each other.

Bounds (+ READING: the tick in which the limit passes, the tick that acts on it and the tick
whose published state shows it):
- wbic: the sim damps the joints no_command_damping_s (sim.yaml) after its last command;
- phase_manager: the WBIC damps phase_manager_timeout_s (wbic.yaml) after the last heartbeat
  it heard (its damping reason names it);
- mpc (in LANDING): the WBIC, in lock-step, damps mpc_max_age_s (wbic.yaml) after the last
  solution it heard; the phase manager goes DAMPING mpc_timeout_s (phase_manager.yaml) after
  the last it heard, + its reaction outside the lock-step (MANAGER_REACTION_WALL_S of wall
  time at the run's RTF);
- sim: sim time stops; the phase manager goes DAMPING sim_lost_wall_s of wall time after the
  last state (+ its 0.5 s check period), and the goal ends DAMPING;
- planner, recorder: no one needs them in flight: the jump ends as it would; for the planner,
  the next goal that needs a plan fails PLAN_FAILED once DDS drops the killed planner (its
  participant lease, config/fastdds_profile.xml), and the killed recorder's bag opens (it
  loses at most flush_period_s).
"""
import json
import os
import re
import signal
import subprocess
import time

import numpy as np
import pytest
import rclpy
from graph_harness import ROOT, domain_id_for, process_group_alive, running_graph, spin_until
from humanoid_msgs.action import ExecuteMotion
from humanoid_msgs.msg import ActuatorState, ControlPhase, JointCommand, MpcSolution, RobotState
from humanoid_msgs.srv import ResetSim
from rclpy.action import ActionClient
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_msgs.msg import Header

from humanoid_description import graph
from humanoid_description.parameters import yaml_parameters

pytestmark = pytest.mark.slow

DOMAIN = domain_id_for('faults')
MOTION = 'vertical_jump'
NODES = ['recorder', 'sim', 'planner', 'mpc', 'wbic', 'phase_manager']
TICK = 1.0 / yaml_parameters('sim.yaml', 'sim_node')['control_rate_hz']
SIM = yaml_parameters('sim.yaml', 'sim_node')
WBIC = yaml_parameters('wbic.yaml', 'wbic_node')
MANAGER = yaml_parameters('phase_manager.yaml', 'phase_manager_node')
PLANNER_WAIT_S = 3.0
WBIC_LOST_TICK_WALL_S = 0.1


def participant_lease_s():
    """The participant lease of config/fastdds_profile.xml (the graph's), s."""
    import xml.etree.ElementTree as ElementTree
    profile = os.environ.get('FASTRTPS_DEFAULT_PROFILES_FILE') or os.path.join(
        ROOT, 'config', 'fastdds_profile.xml')
    lease = ElementTree.parse(profile).find('.//{http://www.eprosima.com}leaseDuration')
    assert lease is not None, f'no leaseDuration in {profile}'
    return sum(float(lease.findtext(f'{{http://www.eprosima.com}}{part}', '0')) * scale
               for part, scale in (('sec', 1.0), ('nanosec', 1e-9)))


# s of wall time: a SIGKILLed planner's service stays discovered until its participant lease
# runs out, then the waiting goal fails; + 10 s for the announcements and the goal's own waits.
PLANNER_LOST_S = participant_lease_s() + 10.0
# (node killed, phase it is killed in)
FAULTS = [('wbic', ControlPhase.FLIGHT), ('phase_manager', ControlPhase.FLIGHT),
          ('mpc', ControlPhase.LANDING), ('sim', ControlPhase.FLIGHT),
          ('planner', ControlPhase.FLIGHT), ('recorder', ControlPhase.FLIGHT)]
READING = 3 * TICK + 1e-9
# s of wall time: the phase manager is outside the lock-step and acts on the newest state when
# it gets the CPU, which it shares with the recorder and the MPC (start.sh's placement; an MPC
# solve is 10-20 ms). While the sim runs slower than real time that is within READING, faster
# it is not. Its bound in sim time is the larger of the two (this times the RTF).
MANAGER_REACTION_WALL_S = 0.02
DETECTION = {}     # node -> (detection time, its bound, unit), printed at the end


def seconds(stamp):
    return stamp.sec + 1e-9 * stamp.nanosec


@pytest.fixture(scope='module')
def probe():
    os.environ['ROS_DOMAIN_ID'] = str(DOMAIN)
    rclpy.init()
    node = Node('fault_probe')
    yield node
    node.destroy_node()
    rclpy.shutdown()


class Watch:
    """What the probe hears: states, phases, commands, MPC solutions, heartbeats."""

    def __init__(self, node):
        self.node = node
        self.states, self.phases, self.commands, self.solutions = [], [], [], []
        self.heartbeats, self.actuators, self.joints, self.phase_walls = [], [], [], []
        stream = graph.stream_qos()
        self.subs = [
            node.create_subscription(RobotState, graph.ROBOT_STATE, self.states.append,
                                     stream),
            # Every phase (a depth of 1 kept only the newest: a probe behind the 500 Hz
            # streams missed a vertical jump's 0.28 s FLIGHT on a graph faster than real time).
            node.create_subscription(ControlPhase, graph.CONTROL_PHASE, self._on_phase,
                                     graph.latched_qos(depth=10)),
            node.create_subscription(JointCommand, graph.JOINT_COMMAND, self.commands.append,
                                     stream),
            node.create_subscription(MpcSolution, graph.MPC_SOLUTION, self.solutions.append,
                                     stream),
            node.create_subscription(Header, graph.PHASE_MANAGER_HEARTBEAT,
                                     self.heartbeats.append, graph.latest_state_qos()),
            node.create_subscription(ActuatorState, graph.ACTUATOR_STATE, self.actuators.append,
                                     stream),
            node.create_subscription(JointState, graph.JOINT_STATES, self.joints.append,
                                     stream)]

    def _on_phase(self, msg):
        self.phase_walls.append(time.monotonic())
        self.phases.append(msg)

    def close(self):
        for sub in self.subs:
            self.node.destroy_subscription(sub)

    def phase(self):
        return self.phases[-1].phase if self.phases else None


def node_pids(run_dir):
    with open(os.path.join(run_dir, 'start.out')) as stream:
        return {m.group(1): int(m.group(2))
                for m in re.finditer(r'start\.sh: (\w+) \(pid (\d+)\)', stream.read())}


def sim_damped_at(watch, after):
    """Sim time of the first published tick after `after` whose requested torque is the sim's
    damping -damping_kd qd rather than the last command's PD law (the torque is of the tick's
    last physics step, the joints' state of its end: each law is read at the same lag), or
    None."""
    joints = {seconds(j.header.stamp): j for j in watch.joints}
    held = [c for c in watch.commands if c.mode == JointCommand.MODE_TRACK
            and c.source.startswith('wbic')]
    if not held:
        return None
    c = held[-1]
    for actuator in watch.actuators:
        t = seconds(actuator.header.stamp)
        if t <= after or t not in joints:
            continue
        q, v = np.asarray(joints[t].position), np.asarray(joints[t].velocity)
        requested = np.asarray(actuator.tau_requested)
        damping = np.abs(requested + SIM['damping_kd'] * v).sum()
        tracking = np.abs(requested - (np.asarray(c.tau_ff) + np.asarray(c.kp) * (
            np.asarray(c.q_des) - q) + np.asarray(c.kd) * (np.asarray(c.qd_des) - v))).sum()
        if damping < 0.5 * tracking:
            return t
    return None


def first_damping(watch, after, reason=''):
    """The first damping command heard stamped after `after` whose source holds reason."""
    return next((c for c in watch.commands if seconds(c.header.stamp) > after and
                 c.mode == JointCommand.MODE_DAMPING and reason in c.source), None)


def wbic_damping_at(watch, after, reason=''):
    command = first_damping(watch, after, reason)
    return None if command is None else seconds(command.header.stamp)


def damped_after(probe, watch, limit, window=0.1):
    """Whether every WBIC command the probe heard stamped in (limit, limit + window] (sim s)
    damps, and it heard some. The probe, behind its five 500 Hz streams, can miss commands,
    the first damping one among them: the onset is checked by what follows the limit, not by
    the first damping command heard. (The window ends before a later phase's commands.)"""
    assert spin_until(probe, lambda: any(seconds(c.header.stamp) > limit + window
                                         for c in watch.commands), 30.0), (
        f'no command after {limit + window:.3f} s')
    inside = [c for c in watch.commands if limit < seconds(c.header.stamp) <= limit + window]
    assert inside, f'no command heard in ({limit:.3f}, {limit + window:.3f}] s'
    return all(c.mode == JointCommand.MODE_DAMPING for c in inside)


def heard_at(reason, stamps):
    """The stamp a damping reason names as the last message its node heard ('last heard: T s').

    SIGKILL stops a publisher mid fan-out and ends its reliable repairs, so a probe behind the
    streams can miss the last messages its victim sent: the node's own word is the reference.
    The stamp must be one the probe heard too, or newer than all of them (one it missed).
    """
    heard = re.search(r'last heard: (none|[0-9.]+ s)', reason)
    assert heard, f'no last-heard stamp in {reason!r}'
    if heard.group(1) == 'none':
        return -np.inf
    last = float(heard.group(1)[:-2])
    assert (stamps and last > max(stamps) - 1e-3) or any(abs(last - s) < 1e-3 for s in stamps), (
        f'{reason!r} names a message at {last} s that was never sent')
    return last


def open_bag(run_dir):
    from humanoid_recording.bag_reader import Bag, read_bag
    bag = Bag(os.path.join(run_dir, 'bag'))
    states = read_bag(os.path.join(run_dir, 'bag'), topics=[graph.ROBOT_STATE])
    return bag, len(states[graph.ROBOT_STATE])


@pytest.mark.parametrize('victim, phase', FAULTS, ids=[f[0] for f in FAULTS])
def test_a_node_killed_in_flight_or_landing(probe, tmp_path, victim, phase):
    watch = Watch(probe)
    client = ActionClient(probe, ExecuteMotion, graph.EXECUTE_MOTION_ACTION)
    params = [f'phase_manager:planner_wait_s:={PLANNER_WAIT_S}']
    if victim == 'wbic':
        # Without its controller the lock-step sim waits command_timeout_s of wall time per
        # tick: a tenth of a second, not config/sim.yaml's, takes the no_command_damping_s
        # ticks to the damping in a few seconds (the bound is in sim time, so the same).
        params.append(f'sim:command_timeout_s:={WBIC_LOST_TICK_WALL_S}')
    try:
        with running_graph(tmp_path, NODES, DOMAIN, params=params) as process:
            assert spin_until(probe, client.server_is_ready, 180.0), 'no /execute_motion'
            assert spin_until(probe, lambda: watch.states and
                              seconds(watch.states[-1].header.stamp) > 1.0, 180.0)
            pids = node_pids(tmp_path)
            sent = client.send_goal_async(ExecuteMotion.Goal(motion=MOTION))
            assert spin_until(probe, sent.done, 30.0) and sent.result().accepted
            result = sent.result().get_result_async()
            # The plan (cached after the first run) can take minutes on a loaded machine.
            assert spin_until(probe, lambda: watch.phase() == phase or result.done(), 900.0)
            assert watch.phase() == phase, f'no {phase}: {result.result()}'
            os.kill(pids[victim], signal.SIGKILL)
            killed_wall = time.monotonic()
            killed_sim = seconds(watch.states[-1].header.stamp)
            check = globals()[f'_check_{victim}']
            check(probe, watch, result, killed_sim, killed_wall, client)
            # The others are alive.
            alive = set(probe.get_node_names())
            for name in NODES:
                if name != victim:
                    assert f'{name}_node' in alive, f'{name} went with {victim}'
            assert process.poll() is None and process_group_alive(process.pid)
        # The bag opens and holds the run (recovered when the recorder was the one killed).
        bag, count = open_bag(tmp_path)
        assert count > 100, f'{count} states in the bag'
        if victim == 'recorder':
            assert bag.recovered
        if victim == 'wbic':
            _time_wbic_fault(tmp_path, killed_sim)
        detected, bound, unit = DETECTION.get(victim, (float('nan'), float('nan'), ''))
        print(f'fault {victim}: noticed after {detected:.3f} (bound {bound:.3f}) {unit}')
    finally:
        client.destroy()
        watch.close()


def _check_wbic(probe, watch, result, killed_sim, killed_wall, client):
    bound = SIM['no_command_damping_s'] + READING
    # In lock-step each tick without a command waits command_timeout_s of wall time.
    wait = 60.0 + bound / TICK * WBIC_LOST_TICK_WALL_S
    assert spin_until(probe, lambda: sim_damped_at(watch, killed_sim) is not None, wait)


def _time_wbic_fault(run_dir, killed_sim):
    """The sim's damping onset after the WBIC's kill, timed from the run's bag once the graph
    has stopped: the recorder keeps every message of the 500 Hz streams, where the probe,
    behind them, can miss the last command or the first damped tick."""
    from types import SimpleNamespace

    from humanoid_recording.bag_reader import read_bag
    topics = (graph.JOINT_COMMAND, graph.ACTUATOR_STATE, graph.JOINT_STATES)
    series = read_bag(os.path.join(run_dir, 'bag'), topics=list(topics))
    recorded = SimpleNamespace(commands=series[graph.JOINT_COMMAND].messages,
                               actuators=series[graph.ACTUATOR_STATE].messages,
                               joints=series[graph.JOINT_STATES].messages)
    bound = SIM['no_command_damping_s'] + READING
    onset = sim_damped_at(recorded, killed_sim)
    assert onset is not None, 'the bag holds no damped tick after the kill'
    last = max(seconds(c.header.stamp) for c in recorded.commands
               if c.source.startswith('wbic'))
    detected = onset - last
    DETECTION['wbic'] = (detected, bound, 's sim')
    assert detected <= bound, f'sim damped {detected:.3f} s after the last WBIC command'


def _check_phase_manager(probe, watch, result, killed_sim, killed_wall, client):
    bound = WBIC['phase_manager_timeout_s'] + READING
    assert spin_until(probe, lambda: wbic_damping_at(watch, killed_sim, 'heartbeat'), 120.0)
    damping = first_damping(watch, killed_sim, 'heartbeat')
    # Counted from the last heartbeat the WBIC heard (a kill can cut its fan-out to this probe).
    last = heard_at(damping.source, [seconds(h.stamp) for h in watch.heartbeats])
    DETECTION['phase_manager'] = (seconds(damping.header.stamp) - last, bound, 's sim')
    assert damped_after(probe, watch, last + bound), (
        f'the WBIC still commanded more than {bound:.3f} s after the last heartbeat it heard')
    assert spin_until(probe, lambda: sim_damped_at(watch, killed_sim) is not None or
                      all(c.mode == JointCommand.MODE_DAMPING for c in watch.commands[-20:]),
                      30.0)


def real_time_factor(watch):
    """Sim s per wall s from the take-off to the latest phase the probe heard."""
    takeoff = next(i for i, p in enumerate(watch.phases) if p.phase == ControlPhase.TAKEOFF)
    sim = watch.phases[-1].phase_start_time - watch.phases[takeoff].phase_start_time
    wall = watch.phase_walls[-1] - watch.phase_walls[takeoff]
    return sim / wall if wall > 0.0 else 1.0


def _check_mpc(probe, watch, result, killed_sim, killed_wall, client):
    assert spin_until(probe, lambda: watch.phase() == ControlPhase.DAMPING, 120.0), \
        f'phase {watch.phase()}'
    damping = watch.phases[-1]
    landing = next(p for p in reversed(watch.phases) if p.phase == ControlPhase.LANDING)
    stamps = [seconds(s.header.stamp) for s in watch.solutions]
    # The robot is damped by the WBIC, in lock-step: tick-exact, counted from the last
    # solution the WBIC heard (a kill can cut a solution's fan-out to this probe).
    assert spin_until(probe, lambda: wbic_damping_at(watch, landing.phase_start_time,
                                                     'MPC') is not None, 30.0)
    command = first_damping(watch, landing.phase_start_time, 'MPC')
    last = max(heard_at(command.source, stamps), landing.phase_start_time)
    assert damped_after(probe, watch, last + WBIC['mpc_max_age_s'] + READING), (
        f'the WBIC still commanded more than {WBIC["mpc_max_age_s"] + READING:.3f} s after the '
        f'last MPC solution it heard: {command.source}')
    bound = MANAGER['mpc_timeout_s'] + max(READING,
                                           MANAGER_REACTION_WALL_S * real_time_factor(watch))
    detected = damping.phase_start_time - max(heard_at(damping.cause, stamps),
                                              landing.phase_start_time)
    DETECTION['mpc'] = (detected, bound, 's sim')
    assert detected <= bound, f'DAMPING {detected:.3f} s after the last MPC solution'
    assert 'MPC' in damping.cause or 'mpc' in damping.cause, damping.cause
    assert spin_until(probe, lambda: wbic_damping_at(watch, damping.phase_start_time - TICK),
                      30.0), 'the WBIC did not damp'
    assert spin_until(probe, result.done, 60.0)
    assert result.result().result.outcome == 'DAMPING'


def _check_sim(probe, watch, result, killed_sim, killed_wall, client):
    bound = MANAGER['sim_lost_wall_s'] + 0.5 + 1.0
    assert spin_until(probe, lambda: watch.phase() == ControlPhase.DAMPING, bound + 30.0)
    damping = watch.phases[-1]
    detected = watch.phase_walls[-1] - killed_wall
    DETECTION['sim'] = (detected, bound, 's wall (sim time stops)')
    assert detected <= bound and 'sim is lost' in damping.cause, (detected, damping.cause)
    assert spin_until(probe, result.done, 30.0)
    assert result.result().result.outcome == 'DAMPING'


def _check_planner(probe, watch, result, killed_sim, killed_wall, client):
    assert spin_until(probe, result.done, 600.0), 'the jump did not end'
    outcome = result.result().result
    assert outcome.outcome in ('STOOD', 'FALLEN'), outcome     # the jump ran to its end
    if outcome.outcome == 'STOOD':
        # A goal that needs a plan notices: PLAN_FAILED within planner_wait_s.
        start = time.monotonic()
        sent = client.send_goal_async(ExecuteMotion.Goal(motion='forward_jump'))
        assert spin_until(probe, sent.done, 30.0) and sent.result().accepted
        failed = sent.result().get_result_async()
        assert spin_until(probe, failed.done, PLANNER_LOST_S + 30.0)
        detected = time.monotonic() - start
        DETECTION['planner'] = (detected, PLANNER_LOST_S, 's wall (the next goal)')
        outcome = failed.result().result
        assert outcome.outcome == 'PLAN_FAILED' and 'planner' in outcome.message, outcome
        assert detected <= PLANNER_LOST_S


def _check_recorder(probe, watch, result, killed_sim, killed_wall, client):
    assert spin_until(probe, result.done, 600.0), 'the jump did not end'
    assert result.result().result.outcome in ('STOOD', 'FALLEN')
    DETECTION['recorder'] = (0.0, 0.0, 'none needed (nobody depends on it)')


def test_next_run_motion_works_and_detection_times(tmp_path):
    out = tmp_path / 'run'
    run = subprocess.run([os.path.join(ROOT, 'scripts', 'run_motion.sh'), MOTION, '--out',
                          str(out), '--no-report'], capture_output=True, text=True,
                         timeout=1500)
    with open(out / 'execute_result.json') as stream:
        executed = json.load(stream)
    assert run.returncode == 0, (run.stdout[-2000:], run.stderr[-2000:], executed)
    for node, (detected, bound, unit) in sorted(DETECTION.items()):
        print(f'fault {node}: noticed after {detected:.3f} (bound {bound:.3f}) {unit}')


def test_two_graphs_on_one_host_never_cross_talk(tmp_path):
    """Two sims (each with pd_stand) on two domain ids: each probe sees only its own."""
    other = domain_id_for('faults_other')
    contexts = []
    try:
        seen = {}
        (tmp_path / 'a').mkdir()
        (tmp_path / 'b').mkdir()
        with running_graph(tmp_path / 'a', ['sim', 'pd_stand'], DOMAIN), \
                running_graph(tmp_path / 'b', ['sim', 'pd_stand'], other):
            nodes = {}
            for domain in (DOMAIN, other):
                context = rclpy.Context()
                rclpy.init(context=context, domain_id=domain)
                contexts.append(context)
                node = Node(f'cross_talk_probe_{domain}', context=context)
                states = []
                node.create_subscription(RobotState, graph.ROBOT_STATE, states.append,
                                         graph.stream_qos())
                nodes[domain] = (node, states)
            for domain, (node, states) in nodes.items():
                assert spin_until_in(node, lambda s=states: len(s) > 200, 120.0, context_of(
                    node)), f'domain {domain}: no states'
            # Reset graph A: its ticks restart, B's go on; neither probe sees the other's.
            node_a, states_a = nodes[DOMAIN]
            node_b, states_b = nodes[other]
            reset = node_a.create_client(ResetSim, graph.RESET_SERVICE)
            assert reset.wait_for_service(timeout_sec=30.0)
            future = reset.call_async(ResetSim.Request(initial_pose='stand'))
            assert spin_until_in(node_a, future.done, 30.0, context_of(node_a))
            assert future.result().success
            mark_b = states_b[-1].control_tick
            assert spin_until_in(node_a, lambda: len(states_a) > 300, 60.0, context_of(node_a))
            assert spin_until_in(node_b, lambda: states_b[-1].control_tick > mark_b + 50, 60.0,
                                 context_of(node_b))
            for domain, (node, states) in nodes.items():
                names = [n for n in node.get_node_names() if n in ('sim_node', 'pd_stand_node')]
                assert sorted(names) == ['pd_stand_node', 'sim_node'], (domain, names)
                ticks = [s.control_tick for s in states]
                backs = sum(b < a for a, b in zip(ticks, ticks[1:]))
                seen[domain] = backs
            # Graph A went back once (its reset), graph B never: no state of one in the other.
            assert seen[DOMAIN] == 1 and seen[other] == 0, seen
            # start.sh refuses a second graph on a domain in use.
            refused = subprocess.run([os.path.join(ROOT, 'scripts', 'start.sh'), '--nodes',
                                      'sim', '--domain-id', str(other), '--run-dir',
                                      str(tmp_path / 'c')], capture_output=True, text=True,
                                     timeout=60)
            assert refused.returncode == 3 and 'already running' in refused.stderr
            for node, _ in nodes.values():
                node.destroy_node()
    finally:
        for context in contexts:
            rclpy.shutdown(context=context)


def context_of(node):
    return node.context


def spin_until_in(node, predicate, timeout, context):
    from rclpy.executors import SingleThreadedExecutor
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    end = time.monotonic() + timeout
    try:
        while time.monotonic() < end and not predicate():
            executor.spin_once(timeout_sec=0.05)
    finally:
        executor.remove_node(node)
    return predicate()
