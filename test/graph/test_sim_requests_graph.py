"""Refused /sim/reset and push requests change nothing in a running graph (sim + pd_stand)."""
import os

import numpy as np
import pytest
import rclpy
from graph_harness import domain_id_for, running_graph, spin_until
from humanoid_msgs.msg import RobotState
from humanoid_msgs.srv import ApplyPush, ResetSim
from rclpy.node import Node
from rosgraph_msgs.msg import Clock

from humanoid_description import graph

DOMAIN = domain_id_for('sim_requests')


@pytest.fixture(scope='module')
def probe():
    os.environ['ROS_DOMAIN_ID'] = str(DOMAIN)
    rclpy.init()
    node = Node('sim_requests_probe')
    yield node
    node.destroy_node()
    rclpy.shutdown()


def seconds(stamp):
    return stamp.sec + 1e-9 * stamp.nanosec


def call(node, client, request, timeout=20.0):
    assert client.wait_for_service(timeout_sec=30.0), f'no {client.srv_name}'
    future = client.call_async(request)
    assert spin_until(node, future.done, timeout), f'{client.srv_name} did not answer'
    return future.result()


def test_refused_resets_and_pushes_change_nothing(probe, tmp_path):
    states, clocks = [], []
    probe.create_subscription(RobotState, graph.ROBOT_STATE, states.append, graph.stream_qos())
    probe.create_subscription(Clock, graph.CLOCK, lambda m: clocks.append(seconds(m.clock)),
                              graph.clock_qos())
    reset = probe.create_client(ResetSim, graph.RESET_SERVICE)
    push = probe.create_client(ApplyPush, graph.PUSH_SERVICE)
    with running_graph(tmp_path, ['sim', 'pd_stand'], DOMAIN):
        assert spin_until(probe, lambda: states and seconds(states[-1].header.stamp) > 1.0,
                          90.0), 'the sim did not run under pd_stand'
        bad = [([0.0, 0.0], '3 finite numbers'), ([0.0, float('nan'), 0.6], '3 finite'),
               ([0.0, 0.0, -1.0], 'at least at z'), ([0.0, 0.0, 9.0], 'at most')]
        for position, fragment in bad:
            before = seconds(states[-1].header.stamp)
            request = ResetSim.Request(initial_pose='stand')
            request.base_position = position
            answer = call(probe, reset, request)
            assert not answer.success and fragment in answer.message, answer.message
            count = len(states)
            assert spin_until(probe, lambda n=count: len(states) > n + 20, 30.0)
            # Time ran on from where it was, and the robot still stands where it stood.
            assert seconds(states[-1].header.stamp) > before
            assert 0.5 < states[-1].base_pose.position.z < 0.7
        for request, fragment in ((ResetSim.Request(scene='moon'), 'scene'),
                                  (ResetSim.Request(initial_pose='lying'), 'initial_pose'),
                                  (ResetSim.Request(scene='platform', scene_height=5.0),
                                   'height')):
            answer = call(probe, reset, request)
            assert not answer.success and fragment in answer.message, answer.message
        request = ApplyPush.Request(body='base', duration=0.01)
        request.impulse.x = 1.0e6
        answer = call(probe, push, request)
        assert not answer.success and 'm/s limit' in answer.message, answer.message
        count = len(states)
        assert spin_until(probe, lambda: len(states) > count + 250, 60.0)
        assert 0.5 < states[-1].base_pose.position.z < 0.7
        assert np.linalg.norm([states[-1].base_twist.linear.x,
                               states[-1].base_twist.linear.y]) < 0.2
        # The clock never went back over all the refusals.
        assert all(b >= a for a, b in zip(clocks, clocks[1:]))
        # A good reset still works (and time starts again).
        answer = call(probe, reset, ResetSim.Request(initial_pose='stand'))
        assert answer.success, answer.message
        assert spin_until(probe, lambda: seconds(states[-1].header.stamp) < 0.5, 10.0)
