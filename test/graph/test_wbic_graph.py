"""Full graph (sim, WBIC, phase manager started by scripts/start.sh): stand balance for 10 s,
a 5 N s sideways push at the torso, and a slow crouch-and-rise with a CoM error bound.

Own ROS domain (50 + pid % 50); the graph's process groups are killed in finally.
Each test starts from /sim/reset.

HUMANOID_TEST_SIM=test runs the sim node inside this test's process tree instead of from
scripts/start.sh (same SimNode class and parameter file), for debugging the sim alone.
"""
import os
import signal
import subprocess
import time

import numpy as np
import pytest
from graph_harness import domain_id_for

ROOT = os.path.abspath(os.path.join(os.path.dirname(__file__), '..', '..'))
DOMAIN = domain_id_for('wbic')
COM_ERROR_BOUND = 0.02     # m, |CoM z - ramp reference| during the crouch and the rise


@pytest.fixture(scope='module')
def graph(tmp_path_factory):
    run_dir = tmp_path_factory.mktemp('wbic_graph')
    env = dict(os.environ, ROS_DOMAIN_ID=str(DOMAIN))
    own_sim = os.environ.get('HUMANOID_TEST_SIM', 'start.sh') != 'start.sh'
    nodes = 'wbic,phase_manager' if own_sim else 'sim,wbic,phase_manager'
    procs = [subprocess.Popen(
        [os.path.join(ROOT, 'scripts', 'start.sh'), '--nodes', nodes,
         '--no-record', '--domain-id', str(DOMAIN), '--run-dir', str(run_dir)],
        env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)]
    if own_sim:
        with open(run_dir / 'sim.log', 'w') as log:
            procs.append(subprocess.Popen(
                ['python3', '-c', SIM_LAUNCHER, '--ros-args', '-r', '__node:=sim_node',
                 '--params-file', os.path.join(ROOT, 'config', 'sim.yaml')],
                env=env, stdout=log, stderr=subprocess.STDOUT, start_new_session=True))
    import rclpy
    rclpy.init(domain_id=DOMAIN)
    client = None
    try:
        client = Client(rclpy)
        client.kick()
        yield client
    finally:
        if client is not None:
            client.node.destroy_node()
        rclpy.shutdown()
        for proc in procs:
            try:
                os.killpg(proc.pid, signal.SIGINT)
                proc.wait(timeout=10)
            except (ProcessLookupError, subprocess.TimeoutExpired):
                try:
                    os.killpg(proc.pid, signal.SIGKILL)
                except ProcessLookupError:
                    pass
                proc.wait()


SIM_LAUNCHER = """
import sys
import rclpy
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from humanoid_sim.sim_node import SimNode
rclpy.init(args=sys.argv)
node = SimNode()
executor = SingleThreadedExecutor()
executor.add_node(node)
try:
    executor.spin()
except (KeyboardInterrupt, ExternalShutdownException):
    pass
"""


class Client:
    def __init__(self, rclpy):
        from humanoid_description import graph as topics
        from humanoid_description.model import load_pinocchio_model
        from humanoid_msgs.msg import ControlPhase, JointCommand, RobotState
        from humanoid_msgs.srv import ApplyPush, ResetSim
        from rcl_interfaces.srv import SetParameters
        import pinocchio as pin
        self.pin = pin
        self.rclpy = rclpy
        self.node = rclpy.create_node('wbic_graph_test')
        self.model = load_pinocchio_model()
        self.data = self.model.createData()
        self.states, self.commands, self.phases = [], [], []
        # A deep queue: this probe is not in the lock-step and must not lose states on a
        # loaded machine (the graph's own depth is sized for its members).
        probe_qos = topics.stream_qos()
        probe_qos.depth = 5000
        self.node.create_subscription(RobotState, topics.ROBOT_STATE, self.states.append,
                                      probe_qos)
        self.node.create_subscription(JointCommand, topics.JOINT_COMMAND,
                                      self.commands.append, probe_qos)
        self.node.create_subscription(ControlPhase, topics.CONTROL_PHASE, self.phases.append,
                                      topics.latched_qos())
        self.reset_client = self.node.create_client(ResetSim, topics.RESET_SERVICE)
        self.push_client = self.node.create_client(ApplyPush, topics.PUSH_SERVICE)
        self.param_client = self.node.create_client(SetParameters, '/wbic_node/set_parameters')
        self.ResetSim, self.ApplyPush, self.SetParameters = ResetSim, ApplyPush, SetParameters

    def spin(self, seconds):
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.rclpy.spin_once(self.node, timeout_sec=0.05)

    def call(self, client, request, timeout=30.0):
        assert client.wait_for_service(timeout_sec=timeout), client.srv_name
        future = client.call_async(request)
        end = time.monotonic() + timeout
        while not future.done() and time.monotonic() < end:
            self.rclpy.spin_once(self.node, timeout_sec=0.05)
        assert future.done(), f'{client.srv_name} did not answer'
        return future.result()

    def kick(self):
        end = time.monotonic() + 60.0
        while time.monotonic() < end and (self.node.count_subscribers('/robot_state') < 3
                                           or self.node.count_publishers('/joint_command') < 1):
            self.spin(0.2)
        self.spin(2.0)
        request = self.ResetSim.Request()
        request.scene, request.initial_pose = 'flat', 'stand'
        assert self.call(self.reset_client, request).success
        self.wait_ticks(10, timeout=30.0)

    def sim_time(self):
        stamp = self.states[-1].header.stamp
        return stamp.sec + 1e-9 * stamp.nanosec

    def wait_sim(self, seconds, timeout=None):
        self.spin(0.1)
        start = self.sim_time()
        end = time.monotonic() + (timeout or 20.0 + 15.0 * seconds)
        while self.sim_time() - start < seconds:
            assert time.monotonic() < end, 'the graph is too slow (lock-step stalled?)'
            self.spin(0.1)

    def wait_ticks(self, n, timeout):
        end = time.monotonic() + timeout
        first = len(self.states)
        while len(self.states) - first < n:
            assert time.monotonic() < end, 'no robot states'
            self.spin(0.1)

    def com(self, msg):
        q = self.pin.neutral(self.model)
        p, o = msg.base_pose.position, msg.base_pose.orientation
        q[:7] = [p.x, p.y, p.z, o.x, o.y, o.z, o.w]
        q[7:] = msg.joint_position
        return np.array(self.pin.centerOfMass(self.model, self.data, q))

    def set_param(self, name, value):
        from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
        request = self.SetParameters.Request()
        request.parameters = [Parameter(name=name, value=ParameterValue(
            type=ParameterType.PARAMETER_DOUBLE, double_value=float(value)))]
        result = self.call(self.param_client, request).results[0]
        assert result.successful, result.reason


def tilt(msg):
    o = msg.base_pose.orientation
    return float(np.arccos(np.clip(1.0 - 2.0 * (o.x ** 2 + o.y ** 2), -1.0, 1.0)))


def window(client, since):
    return [s for s in client.states
            if s.header.stamp.sec + 1e-9 * s.header.stamp.nanosec >= since]


def test_balances_10_s(graph):
    start = graph.sim_time()
    graph.wait_sim(10.0)
    states = window(graph, start)
    assert len(states) > 4000
    heights = np.array([s.base_pose.position.z for s in states])
    assert heights.min() > 0.55 and heights.max() < 0.66
    assert max(tilt(s) for s in states) < 0.05
    assert all(all(s.foot_contact) for s in states[-100:]), \
        [list(s.foot_normal_force) for s in states[-100::20]]
    assert all(c.mode == 0 for c in graph.commands[-100:])
    answered = {c.control_tick for c in graph.commands}
    assert all(s.control_tick in answered for s in states[:-5])   # one command per tick


def test_recovers_from_5_ns_sideways_push(graph):
    request = graph.ApplyPush.Request()
    request.body, request.duration = 'base', 0.01
    request.impulse.y = 5.0
    assert graph.call(graph.push_client, request).success
    start = graph.sim_time()
    graph.wait_sim(3.0)
    states = window(graph, start)
    assert max(tilt(s) for s in states) < 0.3
    assert min(s.base_pose.position.z for s in states) > 0.5
    last = states[-50:]
    speed = max(np.linalg.norm([s.base_twist.linear.x, s.base_twist.linear.y]) for s in last)
    assert speed < 0.05
    assert all(all(s.foot_contact) for s in last)
    assert graph.phases[-1].phase_name == 'STAND'


@pytest.mark.parametrize('offset', [-0.06])
def test_tracks_slow_crouch_and_rise(graph, offset):
    rate = 0.05                                        # stand.com_height_rate (m/s)
    graph.spin(0.2)
    com_start = graph.com(graph.states[-1])[2]
    errors = []
    for target in (offset, 0.0):
        graph.set_param('stand.com_height', target)
        start = graph.sim_time()
        z0 = graph.com(window(graph, start)[0] if window(graph, start) else graph.states[-1])[2]
        graph.wait_sim(abs(offset) / rate + 1.0)
        goal = com_start + target
        for s in window(graph, start):
            t = s.header.stamp.sec + 1e-9 * s.header.stamp.nanosec - start
            ref = z0 + np.clip(goal - z0, -rate * t, rate * t)
            errors.append(abs(graph.com(s)[2] - ref))
        assert abs(graph.com(graph.states[-1])[2] - goal) < 0.01
    print(f'crouch-and-rise: max |CoM z error| {max(errors) * 1e3:.1f} mm, '
          f'mean {np.mean(errors) * 1e3:.1f} mm')
    assert max(errors) < COM_ERROR_BOUND
