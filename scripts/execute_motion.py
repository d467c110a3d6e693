#!/usr/bin/env -S python3 -B
"""Send one /execute_motion goal to a running graph, follow it, and keep the run going until
`--settle` s of sim time after touchdown so the recording holds the whole landing.

usage: scripts/execute_motion.py MOTION [--mode aakd|kd] [--param NAME=VALUE]...
                                 [--result PATH] [--timeout S] [--require-recorder]

With a recorder in the graph (--require-recorder: it must be there) the goal is sent once the
recorder subscribes to the topics the run is judged by.
"""
import _env  # noqa: F401  (first: re-runs this script under scripts/env.sh if needed)
import argparse
import json
import sys
import time

from humanoid_description import graph      # the names (its QoS functions import rclpy)

RECORDER_NODE = 'recorder_node'     # humanoid_recording.recorder_node.NODE_NAME
# The topics a run's judgement reads from its bag (scripts/evaluate.py): with a recorder in
# the graph the goal waits until it subscribes to each of them that has a publisher. The
# recorder finds topics by polling the graph; a lock-step graph faster than real time had
# flown its motion before the recorder took /robot_state (a bag without its lift-off).
RECORDED_BEFORE_GOAL = (graph.ROBOT_STATE, graph.CONTROL_PHASE, graph.MOTION_PLAN,
                        graph.JOINT_COMMAND, graph.MPC_SOLUTION, graph.ACTUATOR_STATE)
RECORDER_WAIT_S = 60.0              # wall s: the recorder polls the graph at 2 Hz


def parse_param(text):
    name, sep, value = text.partition('=')
    if not sep or not name:
        raise argparse.ArgumentTypeError(f'expected NAME=VALUE, not {text!r}')
    try:
        return name, float(value)
    except ValueError:
        raise argparse.ArgumentTypeError(f'{name}: {value!r} is not a number') from None


def build_parser():
    """The command line, standard library only: --help answers before the heavy imports."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('motion')
    parser.add_argument('--mode', default='aakd', choices=('aakd', 'kd'))
    parser.add_argument('--param', action='append', type=parse_param, default=[])
    parser.add_argument('--result', default='')
    parser.add_argument('--timeout', type=float, default=900.0, help='wall s for the goal')
    parser.add_argument('--settle', type=float, default=2.5,
                        help='sim s after touchdown to keep running')
    parser.add_argument('--require-recorder', action='store_true',
                        help=f'fail unless {RECORDER_NODE} records the run')
    return parser


def main():
    args = build_parser().parse_args()
    import rclpy
    from rclpy.action import ActionClient
    from rclpy.executors import ExternalShutdownException
    from rclpy.node import Node
    from rosgraph_msgs.msg import Clock

    from humanoid_msgs.action import ExecuteMotion
    from humanoid_msgs.srv import PlanMotion

    rclpy.init()
    node = Node('execute_motion_client')
    sim_time = [0.0]

    def follow_clock():
        # Only while this client waits on sim time: /clock comes at 500 Hz and a subscription
        # held through the goal cost a tenth of a core the lock-step needs.
        return node.create_subscription(Clock, graph.CLOCK, lambda m: sim_time.__setitem__(
            0, m.clock.sec + m.clock.nanosec * 1e-9), graph.clock_qos())
    clock_sub = follow_clock()
    client = ActionClient(node, ExecuteMotion, graph.EXECUTE_MOTION_ACTION)
    outcome = {'motion': args.motion, 'accepted': False}
    try:
        if not client.wait_for_server(timeout_sec=120.0):
            outcome['message'] = 'no /execute_motion server within 120 s'
            return finish(outcome, args.result, 2)
        # The phase manager asks the planner: wait until the whole graph is discovered.
        planner = node.create_client(PlanMotion, graph.PLAN_MOTION_SERVICE)
        if not planner.wait_for_service(timeout_sec=120.0):
            outcome['message'] = f'no {graph.PLAN_MOTION_SERVICE} service within 120 s'
            return finish(outcome, args.result, 2)
        deadline = time.monotonic() + 60.0
        while sim_time[0] <= 0.0 and time.monotonic() < deadline:
            rclpy.spin_once(node, timeout_sec=0.1)
        deadline = time.monotonic() + RECORDER_WAIT_S
        while unrecorded_topics(node, args.require_recorder) and time.monotonic() < deadline:
            rclpy.spin_once(node, timeout_sec=0.1)
        missing = unrecorded_topics(node, args.require_recorder)
        if missing:
            outcome['message'] = (f'the recorder did not subscribe to {", ".join(missing)} '
                                  f'within {RECORDER_WAIT_S:.0f} s: no goal sent')
            return finish(outcome, args.result, 2)
        node.destroy_subscription(clock_sub)
        goal = ExecuteMotion.Goal(motion=args.motion, mode=args.mode,
                                  parameter_names=[n for n, _ in args.param],
                                  parameter_values=[v for _, v in args.param])
        last_phase = ['']

        def on_feedback(message):
            feedback = message.feedback
            if feedback.phase_name != last_phase[0]:
                last_phase[0] = feedback.phase_name
                print(f'execute_motion: {feedback.phase_name} at t={feedback.motion_time:.3f} s',
                      flush=True)
        future = client.send_goal_async(goal, feedback_callback=on_feedback)
        rclpy.spin_until_future_complete(node, future, timeout_sec=60.0)
        handle = future.result()
        if handle is None or not handle.accepted:
            outcome['message'] = 'goal rejected'
            return finish(outcome, args.result, 1)
        outcome['accepted'] = True
        result_future = handle.get_result_async()
        rclpy.spin_until_future_complete(node, result_future, timeout_sec=args.timeout)
        if not result_future.done():
            outcome['message'] = f'no result within {args.timeout:.0f} s'
            handle.cancel_goal_async()
            return finish(outcome, args.result, 1)
        result = result_future.result().result
        outcome.update(success=result.success, outcome=result.outcome,
                       message=result.message, liftoff_time=result.liftoff_time,
                       touchdown_time=result.touchdown_time, settle_time=result.settle_time)
        # Keep the graph running so the bag holds `settle` s after touchdown.
        if result.touchdown_time > 0.0:
            follow_clock()
            end = result.touchdown_time + args.settle
            deadline = time.monotonic() + 300.0
            while sim_time[0] < end and time.monotonic() < deadline:
                rclpy.spin_once(node, timeout_sec=0.1)
        return finish(outcome, args.result, 0 if result.success else 1)
    except ExternalShutdownException:
        outcome['message'] = 'stopped from outside (SIGINT / SIGTERM) before the result'
        return finish(outcome, args.result, 1)
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


def unrecorded_topics(node, required):
    """The RECORDED_BEFORE_GOAL topics with a publisher the graph's recorder does not yet
    subscribe to; [] when it does, or when the graph has no recorder and none is required."""
    if not required and RECORDER_NODE not in node.get_node_names():
        return []
    return [topic for topic in RECORDED_BEFORE_GOAL
            if node.get_publishers_info_by_topic(topic)
            and not any(info.node_name == RECORDER_NODE
                        for info in node.get_subscriptions_info_by_topic(topic))]


def finish(outcome, path, code):
    print('execute_motion: ' + json.dumps(outcome), flush=True)
    if path:
        with open(path, 'w') as f:
            json.dump(outcome, f, indent=2)
    return code


if __name__ == '__main__':
    sys.exit(main())
