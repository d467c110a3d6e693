#!/usr/bin/env -S python3 -B
"""Benchmark of the landing MPC's solve time over closed-loop landing scenarios.

Runs the closed-loop landings of test/unit/test_mpc.py (the nonlinear rigid body stepped with
the MPC re-solved at 10 Hz, and the hard corners at 20 Hz), times every solve() call and prints
the median, 99th percentile and maximum, with OSQP's iteration counts. No pass/fail: timing
depends on the machine and on its load, which is printed alongside.

    scripts/dev/bench_mpc.py
"""
import _env  # noqa: F401  (first: re-runs this script under scripts/env.sh if needed)

import argparse
import dataclasses
import os
import sys
import time
from pathlib import Path

# The test geometry: feet 0.2 m apart, toe +0.085 m / heel -0.05 m in x, CoM 0.55 m up.
CONTACT_POSITIONS = {
    'left_toe': (0.085, 0.1, 0.0),
    'left_heel': (-0.05, 0.1, 0.0),
    'right_toe': (0.085, -0.1, 0.0),
    'right_heel': (-0.05, -0.1, 0.0),
}
TOUCHDOWN_COM_HEIGHT = 0.55
DURATION_S = 2.0
PLANT_SUBSTEP_S = 0.005
# (down speed m/s, pitch rate rad/s, yaw rate rad/s, MPC rate Hz), as in the tests.
SCENARIOS = [
    (0.5, 0.0, 0.0, 10.0), (4.0, 0.0, -4.0, 10.0), (4.0, 3.0, 4.0, 10.0),
    (4.0, -3.0, -4.0, 10.0), (4.0, 3.0, -4.0, 10.0), (4.0, -3.0, 4.0, 10.0),
    (2.0, 6.0, 4.0, 10.0), (2.0, -6.0, -4.0, 10.0), (0.5, 6.0, -4.0, 10.0),
    (4.0, 6.0, 4.0, 20.0), (4.0, -6.0, -4.0, 20.0), (4.0, 6.0, -4.0, 20.0),
    (4.0, -6.0, 4.0, 20.0), (4.0, 4.0, 4.0, 20.0), (3.0, -6.0, 4.0, 20.0),
]
PERCENTILES = (50, 99, 100)


def run_scenario(config, model, contacts, down_speed, pitch_rate, yaw_rate, rate_hz):
    """Closed loop of one landing; (wall times s, CPU times s, iterations, failed solves)."""
    import numpy as np

    from humanoid_mpc.landing_qp import LandingMpc
    from humanoid_mpc.lumped_mass import ANGULAR_VELOCITY, LINEAR_VELOCITY, POSITION, STATE_DIM
    from humanoid_mpc.reference import LandingReference
    mpc = LandingMpc(dataclasses.replace(config, rate_hz=rate_hz))
    state = np.zeros(STATE_DIM)
    centre = contacts.mean(axis=0)
    state[POSITION] = (centre[0], centre[1], TOUCHDOWN_COM_HEIGHT)
    state[ANGULAR_VELOCITY] = (0.0, pitch_rate, yaw_rate)
    state[LINEAR_VELOCITY] = (0.0, 0.0, -down_speed)
    reference = LandingReference(state, config.height_offset, config.pitch_limit)
    mask = np.ones(len(contacts), dtype=bool)
    hold = 1.0 / rate_hz
    substeps = max(1, round(hold / PLANT_SUBSTEP_S))
    times, cpu_times, iterations, failures = [], [], [], 0
    for _ in range(round(DURATION_S * rate_hz)):
        setpoint = reference.setpoint(contacts)
        cpu_start = time.process_time()
        solution = mpc.solve(state, contacts, mask, setpoint)
        cpu_times.append(time.process_time() - cpu_start)
        times.append(solution.solve_time_s)
        iterations.append(solution.iterations)
        failures += not solution.success
        state = model.simulate_rigid_body(state, solution.forces[0], contacts, hold, substeps)
    return times, cpu_times, iterations, failures


def build_parser():
    """The command line, standard library only: --help answers before the heavy imports."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--config', default=str(Path(_env.ROOT) / 'config' / 'mpc.yaml'))
    parser.add_argument('--repeat', type=int, default=3, help='runs of every scenario')
    return parser


def main(argv=None):
    """Run the scenarios and print the statistics."""
    args = build_parser().parse_args(argv)
    import numpy as np

    from humanoid_description.joints import CONTACT_NAMES
    from humanoid_mpc.config import load_mpc_config
    from humanoid_mpc.lumped_mass import LumpedMassModel
    # The time limit of the node would cut slow solves short; measure them instead.
    config = dataclasses.replace(load_mpc_config(args.config), osqp_time_limit_s=0.0)
    model = LumpedMassModel(config.mass, config.body_inertia_matrix(), config.gravity)
    contacts = np.array([CONTACT_POSITIONS[name] for name in CONTACT_NAMES])
    all_times, all_cpu_times, all_iterations, all_failures = [], [], [], 0
    print(f'{"scenario (v_down, pitch rate, yaw rate, Hz)":<44} {"median ms":>9} '
          f'{"p99 ms":>8} {"max ms":>8} {"iter med":>8}')
    for scenario in SCENARIOS:
        times, iterations = [], []
        for _ in range(args.repeat):
            run_times, cpu_times, run_iterations, failures = run_scenario(
                config, model, contacts, *scenario)
            times += run_times
            all_cpu_times += cpu_times
            iterations += run_iterations
            all_failures += failures
        median, p99, worst = np.percentile(times, PERCENTILES) * 1e3
        print(f'{str(scenario):<44} {median:9.2f} {p99:8.2f} {worst:8.2f} '
              f'{np.median(iterations):8.0f}')
        all_times += times
        all_iterations += iterations
    median, p99, worst = np.percentile(all_times, PERCENTILES) * 1e3
    iteration_median, iteration_p99, _ = np.percentile(all_iterations, PERCENTILES)
    print(f'\nall {len(all_times)} solves: median {median:.2f} ms, p99 {p99:.2f} ms, '
          f'max {worst:.2f} ms; OSQP iterations median {iteration_median:.0f}, '
          f'p99 {iteration_p99:.0f}; failed solves {all_failures}')
    cpu_median, cpu_p99, _ = np.percentile(all_cpu_times, PERCENTILES) * 1e3
    print(f'CPU time of the process per solve (less sensitive to other load): median '
          f'{cpu_median:.2f} ms, p99 {cpu_p99:.2f} ms')
    print(f'load average {os.getloadavg()[0]:.2f} on {os.cpu_count()} CPUs (aim: median < 2 ms, '
          'p99 < 5 ms)')
    return 0


if __name__ == '__main__':
    sys.exit(main())
