#!/usr/bin/env -S python3 -B
"""Sim benchmark: physics steps per second with the actuator/battery plugin on and off, and the
lock-step real-time factor of the sim node driven at 500 Hz by a minimal PD controller in
another process (scripts/start.sh --nodes sim,pd_stand). Prints figures; asserts nothing.

usage: scripts/dev/bench_sim.py [--seconds S]
"""
import _env  # noqa: F401  (first: re-runs this script under scripts/env.sh if needed)
import argparse
import os
import signal
import subprocess
import sys
import tempfile
import time

ROOT = _env.ROOT


def steps_per_second(plugin, steps):
    import numpy as np

    from humanoid_actuators import load_default_battery, load_default_model
    from humanoid_description.poses import pose_joint_positions
    from humanoid_sim.simulator import HumanoidSimulator, JointCommandArrays
    sim = HumanoidSimulator(load_default_model(), load_default_battery(), 'flat',
                            actuator_plugin=plugin)
    zeros = np.zeros(16)
    sim.set_command(JointCommandArrays(pose_joint_positions('stand'), zeros, zeros,
                                       np.full(16, 300.0), np.full(16, 6.0)))
    for _ in range(200):
        sim.physics_step()
    start = time.perf_counter()
    for _ in range(steps):
        sim.physics_step()
    return steps / (time.perf_counter() - start)


def graph_real_time_factor(seconds):
    import rclpy
    from humanoid_msgs.msg import RobotState
    from rclpy.node import Node

    from humanoid_description import graph
    domain = 210 + os.getpid() % 10
    run_dir = tempfile.mkdtemp(prefix='bench_sim_')
    process = subprocess.Popen([os.path.join(ROOT, 'scripts', 'start.sh'), '--run-dir',
                                run_dir, '--nodes', 'sim,pd_stand', '--domain-id', str(domain)],
                               stdout=subprocess.DEVNULL, stderr=subprocess.STDOUT,
                               start_new_session=True)
    os.environ['ROS_DOMAIN_ID'] = str(domain)
    rclpy.init()
    node = Node('bench_sim_probe')
    samples = []
    node.create_subscription(
        RobotState, graph.ROBOT_STATE,
        lambda m: samples.append((time.monotonic(), m.header.stamp.sec
                                  + m.header.stamp.nanosec * 1e-9)), graph.stream_qos())
    try:
        deadline = time.monotonic() + 60
        while not samples and time.monotonic() < deadline:
            rclpy.spin_once(node, timeout_sec=0.1)
        time.sleep(1.0)  # let the controller match and the graph settle
        samples.clear()
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            rclpy.spin_once(node, timeout_sec=0.05)
    finally:
        node.destroy_node()
        rclpy.shutdown()
        process.send_signal(signal.SIGTERM)
        process.wait(timeout=10)
    if len(samples) < 2:
        return float('nan')
    (w0, s0), (w1, s1) = samples[0], samples[-1]
    return (s1 - s0) / (w1 - w0)


def build_parser():
    """The command line, standard library only: --help answers before the heavy imports."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--steps', type=int, default=20000)
    parser.add_argument('--seconds', type=float, default=10.0)
    return parser


def main():
    args = build_parser().parse_args()
    off = steps_per_second(False, args.steps)
    on = steps_per_second(True, args.steps)
    print(f'physics steps/s, plugin off: {off:9.0f}')
    print(f'physics steps/s, plugin on:  {on:9.0f}')
    print(f'plugin cost (off/on time ratio): {off / on:.3f}   (aim <= 1.2)')
    rtf = graph_real_time_factor(args.seconds)
    print(f'lock-step real-time factor, sim + PD controller in another process: {rtf:.2f}'
          '   (aim >= 3)')
    return 0


if __name__ == '__main__':
    sys.exit(main())
