#!/usr/bin/env -S python3 -B
"""WBIC compute time per tick (median, p99) on synthetic states, or on states recorded from a
closed loop with the MuJoCo simulator (--sim: the WBIC balancing the robot in STAND).

usage: scripts/dev/bench_wbic.py [--ticks N] [--sim] [--seed S]
Prints, per case, the time of the whole WbicController.compute with the actuator model's
torque rows, as the node runs it (without ROS: state conversion, Pinocchio terms, tasks, QP,
command). The node logs the same figure every 10 s, its publish timed apart.
"""
import _env  # noqa: F401  (first: re-runs this script under scripts/env.sh if needed)
import os

import argparse
import time

ROOT = _env.ROOT


def actuator_model():
    """The actuator model the node loads: the armature of the dynamics and the QP's torque
    rows (without it the benchmark timed a QP the node never solves)."""
    from humanoid_actuators import load_default_model
    return load_default_model()


def synthetic_states(model, n, rng):
    """Stand-like states: joint noise 0.05 rad, tilt 0.05 rad, velocities 0.2 (rad)/s."""
    import numpy as np
    import pinocchio as pin

    from humanoid_description.poses import base_height_on_surface, pose_joint_positions
    from humanoid_wbic.controller import StateData
    states = []
    for _ in range(n):
        qj = pose_joint_positions('stand') + rng.normal(scale=0.05, size=16)
        rot = pin.rpy.rpyToMatrix(*rng.normal(scale=0.05, size=3))
        quat = pin.Quaternion(rot).coeffs()
        states.append(StateData(0.0, np.array([0, 0, base_height_on_surface(model, qj)]),
                                np.array(quat), rng.normal(scale=0.1, size=3),
                                rng.normal(scale=0.2, size=3), qj,
                                rng.normal(scale=0.2, size=16), (True,) * 4))
    return states


def sim_states(n):
    import numpy as np

    from humanoid_actuators import load_default_battery, load_default_model
    from humanoid_description.model import load_pinocchio_model
    from humanoid_sim.simulator import HumanoidSimulator, JointCommandArrays
    from humanoid_wbic.config import load_config_file
    from humanoid_wbic.controller import StateData, WbicController
    actuators = load_default_model()
    sim = HumanoidSimulator(actuators, load_default_battery())
    model = load_pinocchio_model(armature=actuators.reflected_inertia)
    controller = WbicController(model, load_config_file(os.path.join(ROOT, 'config',
                                                                     'wbic.yaml')))
    states = []
    for _ in range(n):
        qw = sim.base_quaternion_wxyz
        state = StateData(sim.time, sim.base_position.copy(), np.r_[qw[1:], qw[0]],
                          sim.base_linear_velocity_world.copy(),
                          sim.base_angular_velocity_world.copy(), sim.joint_positions.copy(),
                          sim.joint_velocities.copy(), tuple(sim.foot_contacts))
        states.append(state)
        c = controller.compute(state, sim.time)
        sim.set_command(JointCommandArrays(c.q_des, c.qd_des, c.tau_ff, c.kp, c.kd,
                                           c.mode == 1))
        sim.step_tick()
    return states


def fake_mpc(controller, stamp):
    import numpy as np

    from humanoid_description.model import GRAVITY
    from humanoid_wbic.references import MpcData
    dyn = controller.dyn
    x = np.zeros(12)
    x[3:6] = dyn.com
    force = np.zeros((15, 4, 3))
    force[:, :, 2] = dyn.mass * GRAVITY / 4
    return MpcData(stamp, 0.1, [True] * 4, force, np.tile(x, (16, 1)))


def bench(controller, states, phase):
    import numpy as np

    from humanoid_description import phases as pm
    controller.set_phase(phase, 0.0)
    ticks = []
    for k, state in enumerate(states):
        state.stamp = 0.002 * k
        if phase == pm.LANDING and k % 50 == 0:
            controller.dyn.update(*_qv(state))
            controller.set_mpc(fake_mpc(controller, state.stamp))
        start = time.perf_counter()
        command = controller.compute(state, state.stamp)
        ticks.append(time.perf_counter() - start)
        if command.mode != 0:
            raise SystemExit(f'damping in the benchmark: {command.reason}')
    return 1e3 * np.array(ticks)


def _qv(state):
    from humanoid_wbic.robot_dynamics import state_from_world_twist
    return state_from_world_twist(state.base_position, state.base_quat,
                                  state.base_linear_velocity, state.base_angular_velocity,
                                  state.joint_position, state.joint_velocity)


def build_parser():
    """The command line, standard library only: --help answers before the heavy imports."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--ticks', type=int, default=2000)
    parser.add_argument('--sim', action='store_true')
    parser.add_argument('--seed', type=int, default=0)
    return parser


def main():
    args = build_parser().parse_args()
    import numpy as np

    from humanoid_description import phases as pm
    from humanoid_description.model import load_pinocchio_model
    from humanoid_wbic.config import load_config_file
    from humanoid_wbic.controller import WbicController
    actuators = actuator_model()
    model = load_pinocchio_model(armature=np.asarray(actuators.reflected_inertia))
    config = load_config_file(os.path.join(ROOT, 'config', 'wbic.yaml'))
    states = (sim_states(args.ticks) if args.sim
              else synthetic_states(model, args.ticks, np.random.default_rng(args.seed)))
    print(f'{len(states)} {"simulated" if args.sim else "synthetic"} states, '
          f'OPENBLAS_NUM_THREADS={os.environ["OPENBLAS_NUM_THREADS"]}')
    for name, phase in (('STAND (body, CoM, posture)', pm.STAND),
                        ('LANDING (body, CM, CoM, posture)', pm.LANDING)):
        controller = WbicController(model, config, actuators)
        bench(controller, states[:100], phase)          # warm-up (OSQP set-up, caches)
        ms = bench(controller, states, phase)
        print(f'{name:34s} tick: median {np.median(ms):.3f} ms, p99 '
              f'{np.percentile(ms, 99):.3f} ms, max {ms.max():.3f} ms')


if __name__ == '__main__':
    main()
