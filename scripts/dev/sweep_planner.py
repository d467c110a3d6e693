#!/usr/bin/env -S python3 -B
"""Sweep each motion's documented parameter ranges through the planner (no graph).

Usage: scripts/dev/sweep_planner.py [--motions a,b] [--mode aakd] [--points N] [--json PATH]

For every parameter of every motion (config/motions.yaml), N values evenly over its documented
range (both ends included; default 3: the ends and the middle) with the other parameters at
their defaults, planned as the planner node would (config/planner.yaml's settings, warm starts
from the converged neighbours of this process). Prints one line per request and a table of
what failed: the ranges are what the planner can do, so a failure inside one is a bug to fix or
a range to narrow (config, service check and docs together).
"""
import _env  # noqa: F401  (first: re-runs this script under scripts/env.sh if needed)
import argparse
import json
import sys
import time


def sweep_requests(library, motion, points):
    """[(names, values)] of one motion: the default, then each parameter over its range."""
    import numpy as np
    spec = library.spec(motion)
    requests = [((), ())]
    for name, pspec in spec.parameters.items():
        for value in np.linspace(pspec.minimum, pspec.maximum, points):
            if not np.isclose(value, pspec.default):
                requests.append(((name,), (float(value),)))
    return requests


def build_parser():
    """The command line, standard library only: --help answers before the heavy imports."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0],
                                     epilog='Exit status 1 if a request failed to plan.')
    parser.add_argument('--motions', default='', help='comma-separated (default: all)')
    parser.add_argument('--mode', default='aakd', choices=('aakd', 'kd'))
    parser.add_argument('--points', type=int, default=3, help='values per range (>= 2)')
    parser.add_argument('--json', default=None, metavar='PATH', help='write the records here')
    return parser


def main(argv=None):
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.points < 2:
        parser.error('--points must be at least 2 (both ends)')
    from humanoid_planner.planner import Planner, PlannerSettings
    planner = Planner(PlannerSettings())
    motions = [m for m in args.motions.split(',') if m] or list(planner.library.names())
    records = []
    for motion in motions:
        if motion not in planner.library.names():
            parser.error(f'unknown motion {motion!r}; motions: {planner.library.names()}')
        for names, values in sweep_requests(planner.library, motion, args.points):
            began = time.perf_counter()
            plan = planner.plan(motion, args.mode, list(names), list(values), use_cache=False)
            stats = plan.stats
            record = {
                'motion': motion, 'mode': args.mode, 'parameters': dict(zip(names, values)),
                'success': bool(stats.success), 'status': stats.solver_status,
                'iterations': int(stats.iterations),
                'solve_time_s': round(stats.solve_time_s, 2),
                'cpu_time_s': round(stats.solve_cpu_time_s, 2),
                'build_time_s': round(stats.build_time_s, 2),
                'wall_time_s': round(time.perf_counter() - began, 2),
                'warm_started_from': stats.warm_started_from,
                'max_torque_ratio': round(float(stats.max_torque_ratio), 3),
            }
            records.append(record)
            print(json.dumps(record), flush=True)
    failed = [r for r in records if not r['success']]
    print(f'\n{len(records) - len(failed)} of {len(records)} requests planned')
    for r in failed:
        print(f'  FAILED {r["motion"]} {r["parameters"]}: {r["status"]}')
    if args.json:
        with open(args.json, 'w', encoding='utf-8') as stream:
            json.dump(records, stream, indent=2)
    return 1 if failed else 0


if __name__ == '__main__':
    sys.exit(main())
