"""The phase manager node alone: a goal that arrives before its first /clock fails cleanly.

With use_sim_time a node's time is 0 until its first /clock. A plan stamped 0, with the plan
receipt's deadlines timed from 0, expired the moment the clock came (a graph trial was lost
that way): the node must wait for the clock, and say so when none comes.
"""
import os

import pytest
import rclpy
from graph_harness import domain_id_for, running_graph, spin_until
from rclpy.action import ActionClient
from rclpy.node import Node

from humanoid_description import graph
from humanoid_msgs.action import ExecuteMotion

DOMAIN = domain_id_for('phase_manager')


@pytest.fixture(scope='module')
def probe():
    os.environ['ROS_DOMAIN_ID'] = str(DOMAIN)
    rclpy.init()
    node = Node('phase_manager_probe')
    yield node
    node.destroy_node()
    rclpy.shutdown()


def test_a_goal_without_sim_time_fails_plan_failed_naming_the_clock(probe, tmp_path):
    client = ActionClient(probe, ExecuteMotion, graph.EXECUTE_MOTION_ACTION)
    with running_graph(tmp_path, ['phase_manager'], DOMAIN,
                       params=['phase_manager:planner_wait_s:=1.0']) as process:
        assert spin_until(probe, client.server_is_ready, 60.0), 'no /execute_motion server'
        goal = ExecuteMotion.Goal(motion='backflip')
        sent = client.send_goal_async(goal)
        assert spin_until(probe, sent.done, 10.0) and sent.result().accepted
        result = sent.result().get_result_async()
        # planner_wait_s (1 s of wall time) for the clock, then the result: no hang.
        assert spin_until(probe, result.done, 15.0), 'no result: the goal hangs without a clock'
        outcome = result.result().result
        assert not outcome.success
        assert outcome.outcome == 'PLAN_FAILED', outcome.message
        assert 'no sim time' in outcome.message and '/clock' in outcome.message
        assert process.poll() is None                    # the node is still up
    client.destroy()
