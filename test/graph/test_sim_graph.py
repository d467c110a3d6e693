"""The sim node in a graph started by scripts/start.sh, probed from this (separate) process."""
import os
import subprocess
import time

import numpy as np
import pytest
import rclpy
from graph_harness import (START, domain_id_for, process_group_alive, running_graph,
                           spin_until, stop_graph)
from humanoid_msgs.msg import ActuatorState, JointCommand, RobotState
from rclpy.node import Node
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState

from humanoid_description import graph
from humanoid_description.joints import JOINT_NAMES, NUM_JOINTS
from humanoid_description.poses import pose_joint_positions

DOMAIN = domain_id_for('sim_graph')


@pytest.fixture(scope='module')
def probe():
    os.environ['ROS_DOMAIN_ID'] = str(DOMAIN)
    rclpy.init()
    node = Node('sim_graph_probe')
    yield node
    node.destroy_node()
    rclpy.shutdown()


class Recorder:
    def __init__(self, node):
        self.states, self.clock, self.joints, self.actuators = [], [], [], []
        qos = graph.stream_qos()
        node.create_subscription(RobotState, graph.ROBOT_STATE, self.states.append, qos)
        node.create_subscription(Clock, graph.CLOCK, self.clock.append, graph.clock_qos())
        node.create_subscription(JointState, graph.JOINT_STATES, self.joints.append, qos)
        node.create_subscription(ActuatorState, graph.ACTUATOR_STATE, self.actuators.append,
                                 qos)


def command_for(state, q_des, kp=300.0, kd=6.0, tau_ff=None):
    msg = JointCommand()
    msg.control_tick = state.control_tick
    msg.source = 'test'
    msg.name = list(JOINT_NAMES)
    msg.q_des = list(map(float, q_des))
    msg.qd_des = [0.0] * NUM_JOINTS
    msg.tau_ff = [0.0] * NUM_JOINTS if tau_ff is None else list(map(float, tau_ff))
    msg.kp = [kp] * NUM_JOINTS
    msg.kd = [kd] * NUM_JOINTS
    return msg


def test_sim_answers_commands_and_stops_on_sigterm(probe, tmp_path):
    rec = Recorder(probe)
    pub = probe.create_publisher(JointCommand, graph.JOINT_COMMAND, graph.stream_qos())
    with running_graph(tmp_path, ['sim'], DOMAIN) as process:
        assert spin_until(probe, lambda: rec.states, 30.0), 'no /robot_state from the sim'
        assert spin_until(probe, lambda: rec.clock and rec.joints and rec.actuators, 10.0)
        # Lock-step: the sim waits for our answer. Bend the knees by 0.3 rad and see it move.
        target = pose_joint_positions('stand')
        knee = JOINT_NAMES.index('left_knee')
        target[knee] += 0.3
        answered = set()

        def answer():
            for state in rec.states:
                if state.control_tick not in answered:
                    answered.add(state.control_tick)
                    pub.publish(command_for(state, target))
            return len(answered) >= 400
        assert spin_until(probe, answer, 60.0), 'the sim did not advance under our commands'
        last = rec.states[-1]
        ticks = [s.control_tick for s in rec.states]
        # Ticks only go forward, one at a time (a state may be said twice while unanswered).
        assert all(0 <= b - a <= 1 for a, b in zip(ticks, ticks[1:]))
        # Bent by the command, within the PD's static give under the weight the bent leg takes
        # (kp 300: 0.15 rad = 45 N m; on the stiff ground the knee settles 0.10 rad past).
        assert last.joint_position[knee] - pose_joint_positions('stand')[knee] > 0.2
        assert last.joint_position[knee] == pytest.approx(target[knee], abs=0.15)
        assert len(rec.joints[-1].effort) == NUM_JOINTS
        # /clock comes at clock_rate_hz (config/sim.yaml, 100 Hz: every 5th tick): the last one
        # is at most one clock period behind the last state (two, if this probe took the
        # state before that tick's clock sample), never ahead of it.
        clock = rec.clock[-1].clock
        behind = last.control_tick * 0.002 - (clock.sec + clock.nanosec * 1e-9)
        assert -1e-6 <= behind <= 0.02 + 1e-6
        elapsed = stop_graph(process)
        assert elapsed < 5.0
        assert process.returncode is not None
        assert not process_group_alive(process.pid)


def test_bad_commands_are_logged_and_missing_commands_damp(probe, tmp_path):
    rec = Recorder(probe)
    pub = probe.create_publisher(JointCommand, graph.JOINT_COMMAND, graph.stream_qos())
    # A tenth of a second of wall time per tick without a command, not config/sim.yaml's: the
    # 30 ticks below take 3 s; the laws tested are the same.
    with running_graph(tmp_path, ['sim'], DOMAIN, params=['sim:command_timeout_s:=0.1']):
        assert spin_until(probe, lambda: rec.states, 30.0)
        state = rec.states[-1]
        bad = [command_for(state, np.zeros(NUM_JOINTS - 1)),
               command_for(state, pose_joint_positions('stand'), kp=-1.0),
               command_for(state, pose_joint_positions('stand'),
                           tau_ff=[float('nan')] * NUM_JOINTS)]
        for msg in bad:
            pub.publish(msg)
        time.sleep(1.0)
        assert rec.states[-1].control_tick == state.control_tick, \
            'before any good command the sim waits for the controllers'
        # One good command, then silence: the sim advances on its timeout and damps after 50 ms.
        pub.publish(command_for(rec.states[-1], pose_joint_positions('stand')))
        assert spin_until(probe, lambda: rec.states[-1].control_tick >= 30, 40.0)
        time.sleep(0.5)
    log = (tmp_path / 'logs' / 'sim.log').read_text()
    assert log.count('rejected joint command') >= 1
    assert 'entries, expected' in log
    assert 'joints in damping' in log
    assert 'advancing with the last command' in log


def test_second_graph_on_the_same_domain_is_refused(tmp_path):
    with running_graph(tmp_path / 'a', ['sim'], DOMAIN + 1) if (tmp_path / 'a').mkdir() is None \
            else None:
        time.sleep(1.0)
        second = subprocess.run([START, '--run-dir', str(tmp_path / 'b'), '--nodes', 'sim',
                                 '--domain-id', str(DOMAIN + 1)], capture_output=True,
                                text=True, timeout=30)
        assert second.returncode == 3
        assert 'already running on ROS domain id' in second.stderr
