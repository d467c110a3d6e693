"""A motion starts only from a robot standing still: a goal sent right after a push is refused
with what moves and by how much (the phase manager, before it asks for any plan).

Sim, WBIC and phase manager only (no planner: the refusal comes first), so it is cheap on a
2-core machine. The motions from wherever the robot stands: test/e2e/test_sequence.py.
"""
import os

import numpy as np
import pytest
import rclpy
from graph_harness import domain_id_for, running_graph, spin_until
from humanoid_msgs.action import ExecuteMotion
from humanoid_msgs.msg import RobotState
from humanoid_msgs.srv import ApplyPush
from rclpy.action import ActionClient
from rclpy.node import Node

from humanoid_description import graph

pytestmark = pytest.mark.slow

DOMAIN = domain_id_for('start_pose')


def seconds(stamp):
    return stamp.sec + 1e-9 * stamp.nanosec


@pytest.fixture(scope='module')
def probe():
    os.environ['ROS_DOMAIN_ID'] = str(DOMAIN)
    rclpy.init()
    node = Node('start_pose_probe')
    yield node
    node.destroy_node()
    rclpy.shutdown()


def speed(state):
    return float(np.linalg.norm([state.base_twist.linear.x, state.base_twist.linear.y,
                                 state.base_twist.linear.z]))


def test_a_goal_sent_while_the_robot_moves_after_a_push_is_refused(probe, tmp_path):
    states = []
    probe.create_subscription(RobotState, graph.ROBOT_STATE, states.append, graph.stream_qos())
    push = probe.create_client(ApplyPush, graph.PUSH_SERVICE)
    client = ActionClient(probe, ExecuteMotion, graph.EXECUTE_MOTION_ACTION)
    with running_graph(tmp_path, ['sim', 'wbic', 'phase_manager'], DOMAIN):
        assert spin_until(probe, client.server_is_ready, 90.0), 'no /execute_motion server'
        # 3 s: the robot has settled on its feet after the sim's start and stood still for
        # stand_still_s (1 s); before that a goal waits for the settle instead.
        assert spin_until(probe, lambda: states and seconds(states[-1].header.stamp) > 3.0,
                          240.0), 'the sim did not run under the WBIC'
        assert spin_until(probe, push.service_is_ready, 30.0)
        # 5 N s sideways: the WBIC stand recovers from it (test_wbic_graph.py), and the base
        # moves faster than the 0.1 m/s a standing robot may for a few tenths of a second.
        request = ApplyPush.Request(body='base', duration=0.01)
        request.impulse.y = 5.0
        answer = push.call_async(request)
        assert spin_until(probe, answer.done, 30.0) and answer.result().success
        assert spin_until(probe, lambda: speed(states[-1]) > 0.2, 30.0), 'the push moved nothing'
        sent = client.send_goal_async(ExecuteMotion.Goal(motion='spin180'))
        assert spin_until(probe, sent.done, 10.0) and sent.result().accepted
        result = sent.result().get_result_async()
        assert spin_until(probe, result.done, 30.0), 'no result'
        outcome = result.result().result
        assert not outcome.success and outcome.outcome == 'ABORTED', outcome
        assert outcome.message.startswith('refused: the robot is not standing still'), \
            outcome.message
        assert 'm/s (limit 0.10)' in outcome.message or 'contacts open' in outcome.message, \
            outcome.message
        # The robot was left standing: it recovers from the push.
        count = len(states)
        assert spin_until(probe, lambda: len(states) > count + 1000, 120.0)
        assert 0.5 < states[-1].base_pose.position.z < 0.7 and speed(states[-1]) < 0.1
    client.destroy()
