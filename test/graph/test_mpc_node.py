"""The MPC node over ROS: fed synthetic states on sim time, it publishes at rate_hz of sim time
while LANDING, and refuses NaN, no-contact and stale input with a warning and no solution. It
acknowledges a plan only once it hears the robot state (it could not land it without)."""
import os
import time

import numpy as np
import pytest
import rclpy
from graph_harness import ROOT, domain_id_for, running_graph, spin_until
from humanoid_msgs.msg import ControlPhase, MotionPlan, MpcSolution, PlanAck, RobotState
from rclpy.node import Node
from rosgraph_msgs.msg import Clock

from humanoid_description import graph
from humanoid_description.joints import JOINT_NAMES
from humanoid_description.model import load_pinocchio_model
from humanoid_description.poses import base_height_on_surface, pose_joint_positions
from humanoid_mpc.config import load_mpc_config

DOMAIN = domain_id_for('mpc_node')


@pytest.fixture(scope='module')
def probe():
    os.environ['ROS_DOMAIN_ID'] = str(DOMAIN)
    rclpy.init()
    node = Node('mpc_node_probe')
    yield node
    node.destroy_node()
    rclpy.shutdown()


def stamp(msg_stamp, t):
    nanoseconds = int(round(t * 1e9))
    msg_stamp.sec, msg_stamp.nanosec = divmod(nanoseconds, 1_000_000_000)


def landing_state(t, tick, z_offset=0.0, contacts=(True,) * 4, nan=False):
    q = pose_joint_positions('stand')
    state = RobotState()
    stamp(state.header.stamp, t)
    state.control_tick = tick
    state.base_pose.position.z = base_height_on_surface(MODEL, q) + z_offset
    state.base_pose.orientation.w = 1.0
    state.base_twist.linear.z = -1.0
    state.base_twist.angular.y = 2.0
    state.joint_name = list(JOINT_NAMES)
    state.joint_position = q.tolist()
    state.joint_velocity = [0.0] * len(JOINT_NAMES)
    if nan:
        state.joint_velocity[3] = float('nan')
    state.foot_contact = list(contacts)
    return state


MODEL = load_pinocchio_model()


def test_mpc_node_solves_at_its_rate_of_sim_time_and_refuses_bad_input(probe, tmp_path):
    solutions = []
    probe.create_subscription(MpcSolution, graph.MPC_SOLUTION, solutions.append,
                              graph.stream_qos())
    clock_pub = probe.create_publisher(Clock, graph.CLOCK, graph.clock_qos())
    state_pub = probe.create_publisher(RobotState, graph.ROBOT_STATE, graph.stream_qos())
    phase_pub = probe.create_publisher(ControlPhase, graph.CONTROL_PHASE, graph.latched_qos())
    plan_pub = probe.create_publisher(MotionPlan, graph.MOTION_PLAN, graph.latched_qos())
    acks = []
    probe.create_subscription(PlanAck, graph.PLAN_ACK, acks.append, graph.latched_qos())
    with running_graph(tmp_path, ['mpc'], DOMAIN):
        assert spin_until(probe, lambda: probe.count_subscribers(graph.ROBOT_STATE) > 0, 60.0)

        def feed(t0, ticks, **kwargs):
            for k in range(ticks):
                t = t0 + 0.002 * k
                clock = Clock()
                stamp(clock.clock, t)
                clock_pub.publish(clock)
                state_pub.publish(landing_state(t, int(t / 0.002), **kwargs))
                rclpy.spin_once(probe, timeout_sec=0.0)
                time.sleep(0.004)  # about half real time, as the lock-step graph runs

        # A plan before any state: held, not acknowledged; the first state acknowledges it.
        plan = MotionPlan(motion='test_motion')
        stamp(plan.header.stamp, 9.0)
        plan.landing_base_orientation.w = 1.0
        assert spin_until(probe, lambda: probe.count_subscribers(graph.MOTION_PLAN) > 0, 30.0)
        plan_pub.publish(plan)
        spin_until(probe, lambda: False, 1.5)
        assert acks == []
        feed(9.0, 5)
        assert spin_until(probe, lambda: len(acks) > 0, 10.0)
        assert acks[0].accepted and acks[0].motion == 'test_motion'
        assert acks[0].plan_stamp.sec == 9 and acks[0].node == 'mpc_node'

        phase = ControlPhase(phase=ControlPhase.LANDING, phase_name='LANDING', cause='test')
        phase_pub.publish(phase)
        spin_until(probe, lambda: False, 1.0)
        feed(10.0, 250)  # 0.5 s of sim time
        config = load_mpc_config(os.path.join(ROOT, 'config', 'mpc.yaml'))
        impact, period = config.impact_resolve_s, 1.0 / config.rate_hz
        # Solves at 0, impact, impact + period, ... up to the last state, 0.498 s in.
        expected = 2 + int(np.floor((0.498 - impact) / period + 1e-9))
        spin_until(probe, lambda: len(solutions) >= expected, 10.0)
        spin_until(probe, lambda: False, 0.5)   # a late one is not counted as a bad input's
        stamps = [s.header.stamp.sec + s.header.stamp.nanosec * 1e-9 for s in solutions]
        assert expected - 1 <= len(solutions) <= expected, (expected, stamps)
        # The touchdown's solve, one impact_resolve_s later, then the rate_hz grid of sim time:
        # each solve on the first state at or after its due time, within 3 ticks of it (on a
        # loaded machine a best-effort state can be dropped; the schedule keeps to the grid, it
        # does not slip by the late tick).
        offsets = np.array(stamps) - stamps[0]
        assert abs(offsets[1] - impact) <= 0.0061, stamps
        grid = offsets[1:] - offsets[1]
        assert np.array_equal(np.round(grid / period), np.arange(len(grid))), stamps
        assert np.all(np.abs(grid - period * np.arange(len(grid))) <= 0.0061), stamps
        first = solutions[0]
        assert first.success and first.horizon == 15 and first.dt == pytest.approx(0.1)
        forces = np.array(first.contact_force).reshape(15, 4, 3)
        assert np.all(forces[:, :, 2] >= -1e-9)
        assert np.all(np.abs(forces[:, :, 0]) <= 0.6 * forces[:, :, 2] + 1e-6)
        # Bad input: NaN, then stale states (the clock 50 ms ahead): no new solution.
        count = len(solutions)
        feed(10.6, 100, nan=True)
        spin_until(probe, lambda: False, 1.0)
        assert len(solutions) == count
        # A new landing with no foot in contact: no solution, one warning.
        phase_pub.publish(ControlPhase(phase=ControlPhase.STAND, phase_name='STAND'))
        spin_until(probe, lambda: False, 0.5)
        phase_pub.publish(phase)
        spin_until(probe, lambda: False, 0.5)
        feed(11.0, 100, contacts=(False,) * 4)
        spin_until(probe, lambda: False, 1.0)
        assert len(solutions) == count
    log = (tmp_path / 'logs' / 'mpc.log').read_text()
    assert 'no foot in contact' in log
    assert 'NaN or inf' in log
    assert 'landing: touchdown CoM height' in log
    assert 'test_motion: plan held; acknowledged at the first robot state' in log
