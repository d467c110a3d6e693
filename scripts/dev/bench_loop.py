#!/usr/bin/env -S python3 -B
"""The 500 Hz loop's tick times in a recorded run, while the planner solved and otherwise.

Usage: scripts/dev/bench_loop.py RUN_DIR... [--json PATH]

A tick is one /robot_state of the lock-step sim; its wall time is the gap between two states'
receive times at the recorder (the bag's log times). The solve window of a plan is the
solve_time_s its /motion_plan carries, ending when the plan was received; a cached plan has no
window. Per run it prints the ticks inside the solve windows and outside them: count, real-time
factor (sim seconds per wall second over the window) and the tick time's median, 90th and
99th percentiles. To make a run that solves in the graph:
``HUMANOID_PLAN_CACHE= scripts/run_motion.sh spin180`` (an empty cache: every plan solved).
Say whether the machine was idle: the pair of lock-step nodes shares a CPU with nothing else
(scripts/start.sh, CPU placement), so other work on the machine shows here.
"""
import _env  # noqa: F401  (first: re-runs this script under scripts/env.sh if needed)
import argparse
import json
import math
import os
import sys

from humanoid_description import graph      # the names (its QoS functions import rclpy)


def solve_windows(plan_series):
    """[(start_ns, end_ns)] of the plans solved while the run was recorded (a plan the phase
    manager re-publishes in the robot's frame carries its solve's stats: one window)."""
    windows = []
    for log_ns, msg in zip(plan_series.log_time_ns, plan_series.messages):
        stats = msg.stats
        if stats.from_cache or not math.isfinite(stats.solve_time_s):
            continue
        start = int(log_ns - stats.solve_time_s * 1e9)
        if not any(abs(start - other) < 1e9 * stats.solve_time_s / 2 for other, _ in windows):
            windows.append((start, int(log_ns)))
    return windows


def tick_figures(receive_ns, control_period_s, inside):
    """Figures of the ticks whose end lies where ``inside`` (bool per gap) is True."""
    import numpy as np
    gaps_ms = np.diff(receive_ns) / 1e6
    gaps = gaps_ms[inside]
    if gaps.size == 0:
        return {'ticks': 0}
    p50, p90, p99 = np.percentile(gaps, [50, 90, 99])
    return {'ticks': int(gaps.size), 'real_time_factor': control_period_s * 1e3 / gaps.mean(),
            'tick_ms_p50': float(p50), 'tick_ms_p90': float(p90), 'tick_ms_p99': float(p99),
            'tick_ms_max': float(gaps.max())}


def run_figures(run_dir, control_period_s):
    """{'solving': figures, 'not_solving': figures, 'windows_s': [...]} of one run folder."""
    import numpy as np

    from humanoid_recording.bag_reader import BagError, read_bag
    bag = os.path.join(run_dir, 'bag')
    series = read_bag(bag, topics=[graph.ROBOT_STATE], decode=False)[graph.ROBOT_STATE]
    try:
        plans = read_bag(bag, topics=[graph.MOTION_PLAN])[graph.MOTION_PLAN]
        windows = solve_windows(plans)
    except BagError:
        windows = []
    receive = np.asarray(series.log_time_ns, dtype=np.int64)
    ends = receive[1:]
    solving = np.zeros(ends.shape, dtype=bool)
    for start, end in windows:
        solving |= (ends >= start) & (ends <= end)
    return {'run': run_dir,
            'windows_s': [round((end - start) / 1e9, 3) for start, end in windows],
            'solving': tick_figures(receive, control_period_s, solving),
            'not_solving': tick_figures(receive, control_period_s, ~solving)}


def line(label, fig):
    if not fig['ticks']:
        return f'  {label:12s} no ticks'
    return (f'  {label:12s} {fig["ticks"]:6d} ticks  RTF {fig["real_time_factor"]:.2f}  tick ms '
            f'p50 {fig["tick_ms_p50"]:.2f}  p90 {fig["tick_ms_p90"]:.2f}  '
            f'p99 {fig["tick_ms_p99"]:.2f}  max {fig["tick_ms_max"]:.1f}')


def build_parser():
    """The command line, standard library only: --help answers before the heavy imports."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    parser.add_argument('runs', nargs='+', metavar='RUN_DIR')
    parser.add_argument('--json', metavar='PATH')
    return parser


def main():
    args = build_parser().parse_args()
    from humanoid_description.parameters import yaml_parameters
    from humanoid_recording.bag_reader import BagError
    period = 1.0 / float(yaml_parameters('sim.yaml', 'sim_node')['control_rate_hz'])
    records = []
    for run in args.runs:
        try:
            fig = run_figures(run, period)
        except (BagError, OSError) as error:
            print(f'bench_loop: {run}: {error}', file=sys.stderr)
            return 1
        records.append(fig)
        print(f'{run}: solve windows {fig["windows_s"]} s')
        print(line('solving', fig['solving']))
        print(line('not solving', fig['not_solving']))
    if args.json:
        with open(args.json, 'w') as f:
            json.dump(records, f, indent=1)
    return 0


if __name__ == '__main__':
    sys.exit(main())
