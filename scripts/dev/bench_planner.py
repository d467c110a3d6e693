#!/usr/bin/env -S python3 -B
"""Reproduce Table III: KD and AAKD solve times per motion, cold and warm, beside the paper's.

Usage: scripts/dev/bench_planner.py [--motions a,b] [--modes kd,aakd] [--no-warm] [--json PATH]

Per motion and mode, one cold solve (IPOPT from the reference, as a first request) of the
motion's default request; then, for AAKD and motions with a parameter that keeps the NLP's
shape (distance, height, rotation), one warm solve of a neighbouring request (the parameter 5 %
of its range away) started from the default's solution, as a user sweeping a parameter gets.
Times are IPOPT's, for an already built NLP (the build, once per motion shape and process, is
its own column), wall and CPU. Run on an otherwise idle machine; never two benchmarks at once.
"""
import _env  # noqa: F401  (first: re-runs this script under scripts/env.sh if needed)
import argparse
import json
import sys
import time

ALL = ('backflip', 'frontflip', 'spin180', 'forward_jump', 'lateral_jump', 'platform_backflip',
       'table_jump')
SHAPE_PARAMETERS = ('flight_duration',)   # these change the knot count: no warm start
NEIGHBOUR_FRACTION = 0.05                 # of the parameter's documented range


def neighbour_request(library, motion):
    """(names, values) of a request next to the default that keeps the NLP shape, or None."""
    spec = library.spec(motion)
    for name, pspec in spec.parameters.items():
        if name in SHAPE_PARAMETERS or pspec.maximum <= pspec.minimum:
            continue
        step = NEIGHBOUR_FRACTION * (pspec.maximum - pspec.minimum)
        value = pspec.default - step if pspec.default - step >= pspec.minimum else (
            pspec.default + step)
        return [name], [value]
    return None


def record_of(motion, mode, start, plan, wall, parameters):
    stats = plan.stats
    return {
        'motion': motion, 'mode': mode, 'start': start, 'parameters': parameters,
        'success': bool(stats.success), 'status': stats.solver_status,
        'solve_time_s': round(stats.solve_time_s, 3),
        'cpu_time_s': round(stats.solve_cpu_time_s, 3),
        'build_time_s': round(stats.build_time_s, 3),
        'wall_time_s': round(wall, 3),
        'iterations': int(stats.iterations),
        'max_torque_ratio': round(float(stats.max_torque_ratio), 4),
        'max_dynamics_residual': float(stats.max_dynamics_residual),
    }


def solve(planner, motion, mode, start, names=(), values=()):
    began = time.perf_counter()
    plan = planner.plan(motion, mode, list(names), list(values), use_cache=False)
    record = record_of(motion, mode, start, plan, time.perf_counter() - began,
                       dict(zip(names, values)))
    print(json.dumps(record), flush=True)
    return record


def table(records, motions):
    """The Table III lines of the records (one per motion)."""
    from humanoid_recording.report.planner_table import PAPER_TABLE_III
    by_key = {(r['motion'], r['mode'], r['start']): r for r in records}
    lines = [f'{"motion":<18} {"KD s":>7} {"AAKD s":>7} {"ovh %":>6} {"warm s":>7} '
             f'{"KD it":>6} {"AAKD it":>7} {"warm it":>7} {"KD tau":>7} {"AAKD tau":>8} '
             f'{"build s":>8} {"paper KD/AAKD s":>16}']

    def cell(rec, key, fmt):
        if rec is None:
            return '-'
        text = format(rec[key], fmt)
        return text if rec['success'] else text + '!'
    for motion in motions:
        kd = by_key.get((motion, 'kd', 'cold'))
        aakd = by_key.get((motion, 'aakd', 'cold'))
        warm = by_key.get((motion, 'aakd', 'warm'))
        paper = PAPER_TABLE_III.get(motion)
        overhead = '-'
        if kd and aakd and kd['solve_time_s'] > 0:
            overhead = f'{100.0 * (aakd["solve_time_s"] / kd["solve_time_s"] - 1.0):.0f}'
        build = aakd or kd
        lines.append(
            f'{motion:<18} {cell(kd, "solve_time_s", ".2f"):>7} '
            f'{cell(aakd, "solve_time_s", ".2f"):>7} {overhead:>6} '
            f'{cell(warm, "solve_time_s", ".2f"):>7} {cell(kd, "iterations", "d"):>6} '
            f'{cell(aakd, "iterations", "d"):>7} {cell(warm, "iterations", "d"):>7} '
            f'{cell(kd, "max_torque_ratio", ".2f"):>7} '
            f'{cell(aakd, "max_torque_ratio", ".2f"):>8} '
            f'{cell(build, "build_time_s", ".1f"):>8} '
            f'{(f"{paper[0]:.2f}/{paper[1]:.2f}" if paper else "-"):>16}')
    lines.append('(! = solve failed; tau = worst exact eq. (13) torque over the actuator model; '
                 'build = the NLP build of the first mode)')
    return lines


def build_parser():
    """The command line, standard library only: --help answers before the heavy imports."""
    parser = argparse.ArgumentParser(
        description=__doc__.splitlines()[0],
        epilog='Prints one JSON record per solve, then the table.')
    parser.add_argument('--motions', default=','.join(ALL), help='comma-separated motions')
    parser.add_argument('--modes', default='kd,aakd', help='comma-separated: kd, aakd')
    parser.add_argument('--no-warm', action='store_true', help='skip the warm solves')
    parser.add_argument('--json', default=None, metavar='PATH',
                        help='write the records to this file')
    return parser


def main(argv=None):
    parser = build_parser()
    args = parser.parse_args(argv)
    from humanoid_planner.planner import Planner, PlannerSettings
    settings = PlannerSettings()     # config/planner.yaml's
    motions = [m for m in args.motions.split(',') if m]
    modes = [m for m in args.modes.split(',') if m]
    records = []
    for motion in motions:
        # A planner per motion: its first solve per mode pays the NLP build (its own column).
        planner = Planner(settings, warm_start=False)
        if motion not in planner.library.names():
            parser.error(f'unknown motion {motion!r}; motions: {planner.library.names()}')
        for mode in modes:
            records.append(solve(planner, motion, mode, 'cold'))
        neighbour = neighbour_request(planner.library, motion)
        if 'aakd' in modes and neighbour and not args.no_warm:
            planner.warm_start = True
            records.append(solve(planner, motion, 'aakd', 'warm', *neighbour))
    print()
    print('\n'.join(table(records, motions)))
    if args.json:
        with open(args.json, 'w', encoding='utf-8') as stream:
            json.dump(records, stream, indent=2)
    return 0 if all(r['success'] for r in records if r['mode'] == 'aakd') else 1


if __name__ == '__main__':
    sys.exit(main())
