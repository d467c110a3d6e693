"""Sample traffic: publishes messages of every type the graph uses, for the recorder's tests.

Every message is serialized here and the bytes are published raw, so the exact bytes and
the wall time of every publish can be written to a file (pickle) and compared with a bag::

    python test/support/sample_traffic.py --profile stream --rate 500 --duration 3 \\
        --depth 1000 --wait-subscribers 1 --out published.pkl

Profiles: ``stream`` is the three 500 Hz streams (/robot_state, /joint_states,
/joint_command); ``all`` adds one topic of each other graph type (plan, MPC solution, phase,
odometry, battery, actuator state, /clock, /rosout and the ExecuteMotion action's feedback and
status topics).
"""

from __future__ import annotations

import argparse
import math
import os
import pickle
import signal
import sys
import time

import rclpy
from action_msgs.msg import GoalStatus, GoalStatusArray
from geometry_msgs.msg import Point, Vector3
from humanoid_description import graph
from humanoid_msgs.action import ExecuteMotion
from humanoid_msgs.msg import (ActuatorState, ControlPhase, JointCommand, MotionPlan,
                               MpcSolution, PlanKnot, RobotState)
from nav_msgs.msg import Odometry
from rcl_interfaces.msg import Log
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import serialize_message
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import BatteryState, JointState

NUM_JOINTS = 16
JOINTS = [f'joint_{i}' for i in range(NUM_JOINTS)]


def _stamp(msg, t: float) -> None:
    msg.header.stamp.sec = int(t)
    msg.header.stamp.nanosec = int(round((t - int(t)) * 1e9)) % 1_000_000_000


def _arr(i: int, k: float = 1.0) -> list[float]:
    return [math.sin(0.01 * i + j) * k for j in range(NUM_JOINTS)]


def robot_state(i: int, t: float) -> RobotState:
    m = RobotState()
    _stamp(m, t)
    m.header.frame_id = 'world'
    m.control_tick = i
    m.base_pose.position.z = 0.6 + 0.1 * math.sin(0.01 * i)
    m.base_pose.orientation.w = 1.0
    m.base_twist.angular.y = 0.5 * math.cos(0.01 * i)
    m.joint_name = JOINTS
    m.joint_position = _arr(i)
    m.joint_velocity = _arr(i, 2.0)
    m.foot_contact = [True, True, i % 2 == 0, False]
    m.foot_normal_force = [50.0 + i % 7, 51.0, 52.0, 53.0]
    m.non_foot_contact_bodies = ['torso'] if i % 100 == 0 else []
    m.non_foot_contact = bool(m.non_foot_contact_bodies)
    return m


def joint_state(i: int, t: float) -> JointState:
    m = JointState()
    _stamp(m, t)
    m.name = JOINTS
    m.position, m.velocity, m.effort = _arr(i), _arr(i, 2.0), _arr(i, 30.0)
    return m


def joint_command(i: int, t: float) -> JointCommand:
    m = JointCommand()
    _stamp(m, t)
    m.control_tick = i
    m.source = 'wbic/STAND'
    m.q_des, m.qd_des, m.tau_ff = _arr(i), _arr(i, 0.5), _arr(i, 10.0)
    m.kp, m.kd = [40.0] * NUM_JOINTS, [1.0] * NUM_JOINTS
    return m


def actuator_state(i: int, t: float) -> ActuatorState:
    m = ActuatorState()
    _stamp(m, t)
    m.bus_voltage, m.battery_power = 60.0 - 0.001 * i, 300.0
    m.tau_min, m.tau_max = _arr(i, -80.0), _arr(i, 80.0)
    m.tau_requested, m.tau_applied = _arr(i, 20.0), _arr(i, 19.0)
    m.saturated = [j == i % NUM_JOINTS for j in range(NUM_JOINTS)]
    m.saturated_steps = [j % 3 for j in range(NUM_JOINTS)]
    m.physics_steps = 2
    return m


def motion_plan(i: int, t: float) -> MotionPlan:
    m = MotionPlan()
    _stamp(m, t)
    m.motion, m.mode, m.scene = 'backflip', 'aakd', 'flat'
    m.parameter_names, m.parameter_values = ['height'], [0.4]
    m.dt = 0.02
    for k in range(5):
        knot = PlanKnot()
        knot.time = k * m.dt
        knot.base_pose.position.z = 0.6 + 0.01 * k
        knot.base_pose.orientation.w = 1.0
        knot.joint_position, knot.joint_velocity = _arr(k), _arr(k, 3.0)
        knot.contact_position = [Point(x=0.1 * c) for c in range(4)]
        knot.contact_force = [Vector3(z=50.0 + c) for c in range(4)]
        knot.in_contact = [k < 3] * 4
        m.knots.append(knot)
    m.liftoff_time, m.touchdown_time = 0.06, 0.5
    m.flight_joint_position = m.landing_joint_position = _arr(3)
    m.landing_base_orientation.w = 1.0
    m.target_rotation = -2 * math.pi
    m.target_axis.y = 1.0
    m.flight_corrections = ['turn_sync', 'touchdown_timing']
    m.stats.solve_time_s, m.stats.iterations, m.stats.solver_status = 1.5, 42 + i, 'Solve_Succeeded'
    m.stats.max_torque_ratio_per_joint = _arr(i, 0.9)
    return m


def mpc_solution(i: int, t: float) -> MpcSolution:
    m = MpcSolution()
    _stamp(m, t)
    m.control_tick, m.dt, m.horizon = i, 0.1, 15
    m.contact_mask = [True, True, True, False]
    m.contact_force = [float(k) for k in range(15 * 4 * 3)]
    m.reference_state = m.predicted_state = [0.01 * k for k in range(16 * 12)]
    m.success, m.status, m.solve_time_s, m.iterations = True, 'solved', 0.004, 25
    return m


def control_phase(i: int, t: float) -> ControlPhase:
    m = ControlPhase()
    _stamp(m, t)
    m.phase, m.previous_phase = i % 4, (i + 3) % 4
    m.phase_name, m.cause, m.phase_start_time, m.motion = 'FLIGHT', 'lift-off', t, 'backflip'
    return m


def odometry(i: int, t: float) -> Odometry:
    m = Odometry()
    _stamp(m, t)
    m.header.frame_id, m.child_frame_id = 'world', 'base'
    m.pose.pose.position.z = 0.6
    m.pose.pose.orientation.w = 1.0
    m.twist.twist.linear.x = 0.01 * i
    return m


def battery(i: int, t: float) -> BatteryState:
    m = BatteryState()
    _stamp(m, t)
    m.voltage, m.current = 60.0, 5.0 + 0.01 * i
    m.charge = m.capacity = m.percentage = math.nan
    m.design_capacity, m.present = 3.0, True
    return m


def clock(i: int, t: float) -> Clock:
    m = Clock()
    m.clock.sec = int(t)
    m.clock.nanosec = int(round((t - int(t)) * 1e9)) % 1_000_000_000
    return m


def log(i: int, t: float) -> Log:
    m = Log()
    m.stamp.sec = int(t)
    m.level, m.name, m.msg = Log.INFO, 'sample_traffic', f'sample log line {i}'
    m.file, m.function, m.line = 'sample_traffic.py', 'log', 1
    return m


def feedback(i: int, t: float):
    m = ExecuteMotion.Impl.FeedbackMessage()
    m.goal_id.uuid = [k for k in range(16)]
    m.feedback.phase, m.feedback.phase_name = 2, 'FLIGHT'
    m.feedback.phase_time, m.feedback.motion_time = 0.1 * i, 0.2 * i
    return m


def goal_status(i: int, t: float) -> GoalStatusArray:
    m = GoalStatusArray()
    s = GoalStatus()
    s.goal_info.goal_id.uuid = [k for k in range(16)]
    s.goal_info.stamp.sec = i
    s.status = GoalStatus.STATUS_EXECUTING
    m.status_list = [s]
    return m


def _qos(depth: int, latched: bool = False) -> QoSProfile:
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=depth,
                      reliability=ReliabilityPolicy.RELIABLE,
                      durability=(DurabilityPolicy.TRANSIENT_LOCAL if latched
                                  else DurabilityPolicy.VOLATILE))


# topic: (factory, message class, published every n-th tick, latched)
STREAM = {
    graph.ROBOT_STATE: (robot_state, RobotState, 1, False),
    graph.JOINT_STATES: (joint_state, JointState, 1, False),
    graph.JOINT_COMMAND: (joint_command, JointCommand, 1, False),
}
OTHERS = {
    graph.ACTUATOR_STATE: (actuator_state, ActuatorState, 1, False),
    graph.ODOM: (odometry, Odometry, 1, False),
    graph.BATTERY: (battery, BatteryState, 1, False),
    graph.CLOCK: (clock, Clock, 1, False),
    graph.MPC_SOLUTION: (mpc_solution, MpcSolution, 5, False),
    graph.CONTROL_PHASE: (control_phase, ControlPhase, 10, True),
    graph.MOTION_PLAN: (motion_plan, MotionPlan, 20, True),
    '/rosout': (log, Log, 10, True),
    '/execute_motion/_action/feedback': (feedback, ExecuteMotion.Impl.FeedbackMessage, 5,
                                         False),
    '/execute_motion/_action/status': (goal_status, GoalStatusArray, 20, True),
}
PROFILES = {'stream': STREAM, 'all': {**STREAM, **OTHERS}}


def run(profile: str, rate: float, duration: float, depth: int, wait_subscribers: int,
        wait_timeout: float, out: str | None, linger: float,
        only: list[str] | None = None, start_file: str | None = None) -> int:
    """Publish the profile's topics (or ``only`` those) at ``rate`` for ``duration`` s;
    returns the exit status."""
    topics = {k: v for k, v in PROFILES[profile].items() if not only or k in only}
    if not topics:
        print(f'sample_traffic: no topic of {only} in profile {profile}', file=sys.stderr)
        return 2
    rclpy.init()
    node = Node('sample_traffic')
    pubs = {name: node.create_publisher(cls, name, _qos(1 if latched else depth, latched))
            for name, (_, cls, _, latched) in topics.items()}
    published: dict[str, list[tuple[float, bytes]]] = {name: [] for name in topics}
    stop = []
    signal.signal(signal.SIGTERM, lambda *_: stop.append(1))
    end = time.monotonic() + wait_timeout
    while wait_subscribers and time.monotonic() < end and not all(
            p.get_subscription_count() >= wait_subscribers for p in pubs.values()):
        time.sleep(0.02)
    matched = all(p.get_subscription_count() >= wait_subscribers for p in pubs.values())
    # A test may hold the start until it has seen its own recorder subscribe (a subscriber
    # count can include stale participants of killed processes).
    while start_file and not os.path.exists(start_file) and time.monotonic() < end:
        time.sleep(0.02)
    period = 1.0 / rate
    start = time.monotonic()
    ticks = int(round(duration * rate))
    for i in range(ticks):
        if stop:
            break
        due = start + i * period
        delay = due - time.monotonic()
        if delay > 0:
            time.sleep(delay)
        t = 1000.0 + i * period  # a made-up sim time for the header stamps
        for name, (factory, _, every, _) in topics.items():
            if i % every:
                continue
            data = serialize_message(factory(i, t))
            pubs[name].publish(data)
            published[name].append((time.time(), data))
    elapsed = time.monotonic() - start
    time.sleep(linger)  # reliable delivery of the last samples before the writers go
    if out:
        with open(out, 'wb') as f:
            pickle.dump({'published': published, 'elapsed': elapsed, 'matched': matched}, f)
    total = sum(len(v) for v in published.values())
    print(f'sample_traffic: {total} messages on {len(topics)} topics in {elapsed:.2f} s '
          f'({total / max(elapsed, 1e-9):.0f}/s), subscribers matched: {matched}', flush=True)
    node.destroy_node()
    rclpy.try_shutdown()
    return 0


def main(argv: list[str] | None = None) -> int:
    """Console entry (see the module docstring)."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    parser.add_argument('--profile', choices=sorted(PROFILES), default='stream')
    parser.add_argument('--rate', type=float, default=500.0, help='ticks per second')
    parser.add_argument('--duration', type=float, default=3.0, help='s of publishing')
    parser.add_argument('--depth', type=int, default=1000, help='publisher history depth')
    parser.add_argument('--wait-subscribers', type=int, default=0,
                        help='wait until every topic has this many subscribers')
    parser.add_argument('--wait-timeout', type=float, default=15.0)
    parser.add_argument('--linger', type=float, default=0.5,
                        help='s to stay after the last message')
    parser.add_argument('--out', help='pickle of the published bytes and wall times')
    parser.add_argument('--topics', help='comma-separated subset of the profile')
    parser.add_argument('--start-file', help='after the subscribers, wait for this file')
    a = parser.parse_args(argv)
    only = [t for t in (a.topics or '').split(',') if t]
    return run(a.profile, a.rate, a.duration, a.depth, a.wait_subscribers, a.wait_timeout,
               a.out, a.linger, only, a.start_file)


if __name__ == '__main__':
    sys.exit(main())
