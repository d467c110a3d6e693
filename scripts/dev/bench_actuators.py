#!/usr/bin/env -S python3 -B
"""Microseconds per ActuatorModel.clip / torque_limits call for 16 joints (a figure, not a test).

usage: scripts/dev/bench_actuators.py [--repeat N]
"""
import _env  # noqa: F401  (first: re-runs this script under scripts/env.sh if needed)

import argparse
import timeit


def microseconds_per_call(statement, repeat=7, number=20000):
    """Best-of-``repeat`` time of one call of ``statement``, in microseconds."""
    return min(timeit.repeat(statement, repeat=repeat, number=number)) / number * 1e6


def build_parser():
    """The command line, standard library only: --help answers before the heavy imports."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--repeat', type=int, default=7, help='best of this many timings')
    return parser


def main():
    """Time the hot-path calls with random speeds and commands."""
    args = build_parser().parse_args()
    import numpy as np

    from humanoid_actuators import load_default_battery, load_default_model
    model = load_default_model()
    battery = load_default_battery()
    rng = np.random.default_rng(0)
    no_load = model.no_load_speed()
    joint_velocity = rng.uniform(-1.0, 1.0, 16) * no_load
    tau_command = rng.uniform(-1.2, 1.2, 16) * model.peak_torque
    bus_voltage = 52.0

    calls = {
        'clip': lambda: model.clip(tau_command, joint_velocity, bus_voltage),
        'torque_limits': lambda: model.torque_limits(joint_velocity, bus_voltage),
        'battery.power_drawn': lambda: battery.power_drawn(joint_velocity, tau_command),
        'battery.bus_voltage': lambda: battery.bus_voltage(2500.0),
        'numpy a * b (16,), reference': lambda: joint_velocity * tau_command,
    }
    for name, call in calls.items():
        print(f'{name:32s} {microseconds_per_call(call, args.repeat):7.2f} us per call (16 joints)')


if __name__ == '__main__':
    main()
