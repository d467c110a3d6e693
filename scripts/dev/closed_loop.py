#!/usr/bin/env -S python3 -B
"""One motion in closed loop in one process: the graph's libraries without the graph.

The same HumanoidSimulator, PhaseMachine, WbicController and LandingController the nodes run,
exchanging the same messages (RobotState, ControlPhase, MotionPlan, MpcSolution, JointCommand)
in the order of the lock-step graph, with the graph's latencies made explicit and repeatable:
the WBIC gets a phase switch or a plan ``--phase-delay`` ticks after the state that caused it,
and an MPC solution ``--mpc-delay`` ticks after the state it was solved on. The goal is given
at the start with its plan and goes the phase manager's way to TAKEOFF
(humanoid_executive.takeoff_sequence): the robot stands still for stand_still_s, the plan is
moved to where it stands and delivered, and TAKEOFF starts takeoff_lead_s ahead. About 5x
faster than the graph (no DDS, no recorder node): a test bed for tuning, not the system. The
run is written as a rosbag2 bag (DIR/bag) and judged by the very evaluation of
scripts/evaluate.py (DIR/report.json).

usage: scripts/dev/closed_loop.py MOTION [--out DIR] [--mode aakd|kd] [--param NAME=VALUE]...
                              [--wbic NAME=VALUE]... [--mpc NAME=VALUE]... [--phase NAME=VALUE]...
                              [--seed N] [--perturb] [--plan-cache DIR]
"""
import _env  # noqa: F401  (first: re-runs this script under scripts/env.sh if needed)
import argparse
import dataclasses
import json
import os
import sys
import time

from humanoid_description import graph      # the names (its QoS functions import rclpy)

AFTER_TOUCHDOWN_S = 2.2  # s run after the touchdown (the evaluation's window is 2 s)
AFTER_FALL_S = 0.3
# --perturb: as scripts/run_motion.sh --perturb (config/sim.yaml's sim_node values with its
# perturbed_trial section over them).
TOPICS = {graph.ROBOT_STATE: 'humanoid_msgs/msg/RobotState',
          graph.ACTUATOR_STATE: 'humanoid_msgs/msg/ActuatorState',
          graph.MOTION_PLAN: 'humanoid_msgs/msg/MotionPlan',
          graph.CONTROL_PHASE: 'humanoid_msgs/msg/ControlPhase',
          graph.MPC_SOLUTION: 'humanoid_msgs/msg/MpcSolution',
          graph.JOINT_COMMAND: 'humanoid_msgs/msg/JointCommand'}


def ros_parameters(file_name):
    """The flat parameters of a file's first node section (its node's)."""
    import yaml

    from humanoid_description.parameters import config_path, yaml_parameters
    with open(config_path(file_name)) as stream:
        document = yaml.safe_load(stream)
    return yaml_parameters(file_name, next(iter(document)))


def parse_pairs(pairs):
    import yaml
    values = {}
    for pair in pairs:
        name, sep, text = pair.partition('=')
        if not sep:
            sys.exit(f'closed_loop: {pair!r} is not NAME=VALUE')
        values[name] = yaml.safe_load(text)
    return values


def planner_settings():
    """The planner node's settings from config/planner.yaml, made as the node makes them (so a
    plan in the plan cache is the graph's plan for the same request)."""
    from humanoid_planner.planner import DEFAULT_WEIGHTS, PlannerSettings
    from humanoid_planner.planner_node import PlannerNode
    params = ros_parameters('planner.yaml')
    defaults = PlannerSettings()
    values = {n: params.get(n, getattr(defaults, n)) for n in PlannerSettings.scalar_names()}
    weights = {**DEFAULT_WEIGHTS, **params.get('weights', {})}
    values.update({f'weights.{name}': value for name, value in weights.items()})
    return PlannerNode._settings_from(values)


def make_plan(motion, mode, names, values, cache_dir):
    """The plan of a request; cache_dir: the planner node's plan cache folder (plan_cache.py:
    keyed by the request, the settings, the models and the planner's code), '' for none."""
    from humanoid_planner.plan_cache import PlanCache
    from humanoid_planner.planner import Planner
    cache = PlanCache(cache_dir) if cache_dir else None
    plan = Planner(planner_settings(), plan_cache=cache).plan(motion, mode, names, values)
    if not plan.stats.success:
        sys.exit(f'closed_loop: {motion} ({mode}) did not solve: {plan.stats.solver_status}')
    return plan


def phase_message(transition, machine, stamp):
    from humanoid_executive import phase_machine as pm
    from humanoid_msgs.msg import ControlPhase
    msg = ControlPhase()
    msg.header.stamp = stamp
    msg.phase, msg.previous_phase = transition.phase, transition.previous
    msg.phase_name, msg.cause = transition.name, transition.cause
    msg.phase_start_time = float(transition.time)
    motion = machine.motion
    msg.motion = motion.name if motion is not None and transition.phase != pm.STAND else ''
    return msg


class Recorder:
    """The run's messages into DIR/bag (log time = wall time, as the recorder node does)."""

    def __init__(self, bag_dir):
        from rclpy.serialization import serialize_message

        from humanoid_recording.bag_writer import BagWriter
        self.serialize = serialize_message
        self.writer = BagWriter(bag_dir)
        for topic, type_name in TOPICS.items():
            self.writer.add_topic(topic, type_name)

    def write(self, topic, msg):
        self.writer.write(topic, time.time_ns(), self.serialize(msg))

    def close(self):
        self.writer.close()


def build_parser():
    """The command line, standard library only: --help answers before the heavy imports."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('motion')
    parser.add_argument('--out', required=True, help='run folder (DIR/bag, DIR/report.json)')
    parser.add_argument('--mode', default='aakd', choices=('aakd', 'kd'))
    parser.add_argument('--param', action='append', default=[], help='motion parameter')
    parser.add_argument('--wbic', action='append', default=[], help='wbic_node parameter')
    parser.add_argument('--mpc', action='append', default=[], help='mpc_node parameter')
    parser.add_argument('--phase', action='append', default=[],
                        help='phase_manager_node parameter')
    parser.add_argument('--phase-delay', type=int, default=1, help='ticks')
    parser.add_argument('--mpc-delay', type=int, default=2, help='ticks')
    parser.add_argument('--seed', type=int, default=0)
    parser.add_argument('--perturb', action='store_true')
    parser.add_argument('--plan-cache', default='',
                        help="the planner node's plan cache folder (e.g. build/plan_cache)")
    return parser


def main():
    args = build_parser().parse_args()
    import numpy as np
    import yaml

    from humanoid_actuators import load_default_battery, load_default_model
    from humanoid_description.model import load_pinocchio_model, scene_surface_height
    from humanoid_description.parameters import config_path, yaml_parameters
    from humanoid_executive import phase_machine as pm
    from humanoid_executive import takeoff_sequence as ts
    from humanoid_executive.plan_frame import ContactKinematics
    from humanoid_executive.messages import phase_inputs_from_msg
    from humanoid_mpc.config import load_mpc_config
    from humanoid_mpc.landing_controller import LandingController
    from humanoid_mpc.mpc_node import solution_message
    from humanoid_planner.conversion import plan_to_msg
    from humanoid_planner.motions import MotionLibrary
    from humanoid_recording.evaluation import evaluate_bag
    from humanoid_sim.sim_node import actuator_state_message, robot_state_message, stamp_of
    from humanoid_sim.simulator import HumanoidSimulator, JointCommandArrays, Perturbation
    from humanoid_wbic.config import controller_config, flatten_ros_parameters
    from humanoid_wbic.controller import WbicController
    from humanoid_wbic.messages import command_to_msg, mpc_from_msg, plan_from_msg, state_from_msg
    if os.path.exists(os.path.join(args.out, 'bag')):
        sys.exit(f'closed_loop: {args.out}/bag exists')
    os.makedirs(args.out, exist_ok=True)
    # Run in the run folder: MuJoCo writes MUJOCO_LOG.TXT into the working directory when the
    # simulation goes unstable, and that belongs to the run, not to the checkout.
    args.out = os.path.abspath(args.out)
    if args.plan_cache:
        args.plan_cache = os.path.abspath(args.plan_cache)
    os.chdir(args.out)

    motion_params = parse_pairs(args.param)
    library = MotionLibrary.from_yaml()
    try:
        checked = library.check_parameters(args.motion, list(motion_params),
                                           [float(v) for v in motion_params.values()])
        spec = library.spec(args.motion)
    except ValueError as error:
        sys.exit(f'closed_loop: {error}')
    height = next((v for n, v in checked.items()
                   if spec.parameters[n].sets == 'scene_height'), 0.0)
    wall_plan = time.perf_counter()
    plan = make_plan(args.motion, args.mode, list(motion_params),
                     [float(v) for v in motion_params.values()], args.plan_cache)
    print(f'plan: {time.perf_counter() - wall_plan:.1f} s wall, lift-off '
          f'{plan.liftoff_time:.3f} s, touchdown {plan.touchdown_time:.3f} s')

    actuators = load_default_model()
    sim_params = ros_parameters('sim.yaml')
    if args.perturb:
        sim_params.update(yaml_parameters('sim.yaml', 'perturbed_trial'))
    perturbation = Perturbation(
        sim_params['perturb_mass_scale'],
        (sim_params['perturb_friction_min'], sim_params['perturb_friction_max']),
        sim_params['perturb_joint_noise'],
        sim_params['perturb_contact_jitter_s']) if sim_params['perturb'] else None
    sim = HumanoidSimulator(actuators, load_default_battery(), spec.scene,
                            scene_surface_height(spec.scene, height or None),
                            sim_params['physics_rate_hz'], sim_params['control_rate_hz'],
                            sim_params['ground_friction'], rng=np.random.default_rng(args.seed),
                            perturbation=perturbation)
    sim.reset('stand')
    model = load_pinocchio_model(armature=actuators.reflected_inertia)
    with open(config_path('wbic.yaml')) as stream:
        wbic_params = {**flatten_ros_parameters(yaml.safe_load(stream)),
                       **parse_pairs(args.wbic)}
    controller = WbicController(model, controller_config(wbic_params), actuators)
    mpc_params = {**ros_parameters('mpc.yaml'), **parse_pairs(args.mpc)}
    mpc_config = load_mpc_config(config_path('mpc.yaml'))
    mpc_config = dataclasses.replace(mpc_config, **{k: v for k, v in mpc_params.items()
                                                     if hasattr(mpc_config, k)})
    landing = LandingController(mpc_config, model, mpc_params['full_contact_landing'])
    phase_params = {**ros_parameters('phase_manager.yaml'), **parse_pairs(args.phase)}
    machine = pm.PhaseMachine(pm.PhaseMachineConfig(
        **{k: v for k, v in phase_params.items() if k in pm.PhaseMachineConfig().__dict__}))
    surface = phase_params['surface_height']

    # The planner's plan, as the planner node publishes it; the sequence publishes it again,
    # moved to where the robot stands, and that is the plan the consumers execute.
    plan_msg = plan_to_msg(plan, stamp_of(0.0))
    recorder = Recorder(os.path.join(args.out, 'bag'))
    recorder.write(graph.MOTION_PLAN, plan_msg)
    limits = ts.start_limits(phase_params)
    kinematics = ContactKinematics(model)
    sequence = ts.TakeoffSequence(
        machine, args.motion, ts.SequenceTimes.from_values(phase_params),
        lambda at: ts.place_plan(plan_msg, at, kinematics, limits), surface, limits)
    consumers = list(phase_params['plan_consumers'])
    delivered = None      # the plan the consumers hold (each acknowledges it on delivery)

    def receipt(placed):
        held = delivered is placed
        return held, '', [] if held else consumers

    pending = []          # (deliver at tick, kind, payload): the graph's latencies
    mpc_time = None
    end_time = None
    wall_start = time.perf_counter()
    controller.set_phase(pm.STAND, 0.0, '')
    while True:
        state = robot_state_message(sim)
        recorder.write(graph.ROBOT_STATE, state)
        actuator_state = actuator_state_message(sim, state.header.stamp)
        recorder.write(graph.ACTUATOR_STATE, actuator_state)
        controller.set_bus_voltage(actuator_state.bus_voltage, sim.time)
        sim.clear_step_counters()
        now = sim.time
        if sequence.stage != ts.DONE:
            step = sequence.advance(now, time.monotonic(), state, receipt)
            if step.action == ts.REFUSE:
                sys.exit(f'closed_loop: {step.outcome}: {step.reason}')
            if step.action == ts.PUBLISH:
                step.plan.header.stamp = state.header.stamp
                recorder.write(graph.MOTION_PLAN, step.plan)
                pending.append((sim.tick + args.phase_delay, 'plan', step.plan))
            if step.action == ts.TAKEOFF:
                transition = step.transition
                print(f'{now:7.3f} s  STAND -> {transition.name}: {transition.cause}')
                pending.append((sim.tick + args.phase_delay, 'phase', transition))
                recorder.write(graph.CONTROL_PHASE,
                               phase_message(transition, machine, state.header.stamp))
        transition = machine.step(phase_inputs_from_msg(state, now, surface, mpc_time))
        if transition is not None:
            print(f'{now:7.3f} s  {pm.PHASE_NAMES[transition.previous]} -> {transition.name}: '
                  f'{transition.cause}')
            recorder.write(graph.CONTROL_PHASE,
                           phase_message(transition, machine, state.header.stamp))
            pending.append((sim.tick + args.phase_delay, 'phase', transition))
            if transition.phase == pm.LANDING:
                landing.restart()
                end_time = now + AFTER_TOUCHDOWN_S
            if transition.phase in pm.TERMINAL:
                end_time = min(end_time or np.inf, now + AFTER_FALL_S)
        if machine.phase == pm.LANDING:
            step = landing.on_state(state)
            if step.started:
                print(f'{now:7.3f} s  {step.started}')
            if step.solution is not None:
                msg = solution_message(state, step.mask, step.solution)
                recorder.write(graph.MPC_SOLUTION, msg)
                pending.append((sim.tick + args.mpc_delay, 'mpc', msg))
                if msg.success or msg.from_fallback:
                    mpc_time = now
        for item in [p for p in pending if p[0] <= sim.tick]:
            pending.remove(item)
            if item[1] == 'phase':
                controller.set_phase(item[2].phase, item[2].time, args.motion)
            elif item[1] == 'plan':
                controller.set_plan(plan_from_msg(item[2]))
                landing.set_landing_orientation(item[2].landing_base_orientation)
                delivered = item[2]
            else:
                controller.set_mpc(mpc_from_msg(item[2]))
        command = controller.compute(state_from_msg(state), now)
        recorder.write(graph.JOINT_COMMAND, command_to_msg(command, state.control_tick,
                                                        state.header.stamp))
        sim.set_command(JointCommandArrays(command.q_des, command.qd_des, command.tau_ff,
                                           command.kp, command.kd))
        sim.step_tick()
        if (end_time is not None and sim.time >= end_time) or sim.time > 12.0:
            break
    wall = time.perf_counter() - wall_start
    recorder.close()
    evaluation = evaluate_bag(os.path.join(args.out, 'bag'), actuators)
    report = evaluation.as_dict()
    report['closed_loop'] = {'wall_s': wall, 'sim_s': sim.time, 'phase_delay': args.phase_delay,
                             'mpc_delay': args.mpc_delay, 'outcome': machine.phase_name}
    with open(os.path.join(args.out, 'report.json'), 'w') as stream:
        json.dump(report, stream, indent=2, sort_keys=True)
    clipped = evaluation.figures.get('takeoff_clipped_step_fraction', np.nan)
    print(f'{evaluation.summary()}, take-off clipped {100 * clipped:.1f} %, '
          f'{sim.time:.1f} s sim in {wall:.0f} s wall; {args.out}')
    return 0 if evaluation.success else 1


if __name__ == '__main__':
    sys.exit(main())
