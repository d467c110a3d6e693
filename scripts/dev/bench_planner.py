#!/usr/bin/env -S python3 -B
"""Reproduce Table III: KD and AAKD solve time, iterations and worst exact torque ratio per motion.

Usage: scripts/dev/bench_planner.py [--motions a,b] [--modes kd,aakd] [--json PATH]
Solve time is IPOPT's wall time for one solve of an already compiled problem (the NLP build,
done once per motion shape and cached by the planner node, is reported separately), as in the
paper's table. Run on an otherwise idle machine; never two benchmarks at once.
"""
import _env  # noqa: F401  (first: re-runs this script under scripts/env.sh if needed)
import argparse
import json
import sys
import time

PAPER = {  # Table III, s: (KD, AAKD)
    'spin180': (4.09, 4.67), 'forward_jump': (2.43, 3.10), 'lateral_jump': (2.98, 3.24),
    'frontflip': (3.35, 5.29), 'backflip': (6.51, 8.77),
}
ALL = ('backflip', 'frontflip', 'spin180', 'forward_jump', 'lateral_jump', 'platform_backflip',
       'table_jump')


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--motions', default=','.join(ALL))
    parser.add_argument('--modes', default='kd,aakd')
    parser.add_argument('--json', default=None, help='write the records to this file')
    args = parser.parse_args(argv)
    from humanoid_planner.planner import Planner
    planner = Planner()
    records = []
    for motion in args.motions.split(','):
        for mode in args.modes.split(','):
            start = time.perf_counter()
            plan = planner.plan(motion, mode, use_cache=False)
            stats = plan.stats
            record = {
                'motion': motion, 'mode': mode, 'success': bool(stats.success),
                'status': stats.solver_status, 'solve_time_s': round(stats.solve_time_s, 3),
                'build_time_s': round(stats.build_time_s, 3),
                'wall_time_s': round(time.perf_counter() - start, 3),
                'iterations': int(stats.iterations),
                'max_torque_ratio': round(float(stats.max_torque_ratio), 4),
                'max_dynamics_residual': float(stats.max_dynamics_residual),
                'terminal_error': stats.terminal_error,
                'min_check_bus_voltage': round(stats.min_check_bus_voltage, 2),
            }
            records.append(record)
            print(json.dumps(record), flush=True)
    print()
    print(f'{"motion":<18} {"KD s":>7} {"AAKD s":>7} {"ovh %":>6} {"KD it":>6} {"AAKD it":>7} '
          f'{"KD tau":>7} {"AAKD tau":>8} {"paper KD/AAKD s":>16}')
    by_key = {(r['motion'], r['mode']): r for r in records}
    for motion in args.motions.split(','):
        kd, aakd = by_key.get((motion, 'kd')), by_key.get((motion, 'aakd'))
        paper = PAPER.get(motion)
        paper_text = f'{paper[0]:.2f}/{paper[1]:.2f}' if paper else '-'

        def cell(rec, key, fmt):
            if rec is None:
                return '-'
            text = format(rec[key], fmt)
            return text if rec['success'] else text + '!'
        overhead = '-'
        if kd and aakd:
            overhead = f'{100.0 * (aakd["solve_time_s"] / kd["solve_time_s"] - 1.0):.0f}'
        print(f'{motion:<18} {cell(kd, "solve_time_s", ".2f"):>7} '
              f'{cell(aakd, "solve_time_s", ".2f"):>7} {overhead:>6} '
              f'{cell(kd, "iterations", "d"):>6} {cell(aakd, "iterations", "d"):>7} '
              f'{cell(kd, "max_torque_ratio", ".2f"):>7} '
              f'{cell(aakd, "max_torque_ratio", ".2f"):>8} {paper_text:>16}')
    print('(! = solve failed)')
    if args.json:
        with open(args.json, 'w', encoding='utf-8') as stream:
            json.dump(records, stream, indent=2)
    return 0 if all(r['success'] for r in records if r['mode'] == 'aakd') else 1


if __name__ == '__main__':
    sys.exit(main())
