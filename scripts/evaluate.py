#!/usr/bin/env -S python3 -B
"""Evaluate a motion run from its bag alone: writes DIR/report.json, prints one line.

usage: scripts/evaluate.py DIR   (DIR holds bag/; exit 0 only if the motion succeeded)
       [--motion-index I --result PATH --report PATH]   (motion I of a sequence's bag,
       scripts/run_sequence.sh: its execute result and where its report goes)
"""
import _env  # noqa: F401  (first: re-runs this script under scripts/env.sh if needed)
import argparse
import json
import os
import re
import sys

RUN_SUFFIX = re.compile(r'_(seed\d+|\d{8}_\d{6})$')


def read_execute_result(run_dir, path=''):
    """scripts/execute_motion.py's result in the run folder (or at path), or None."""
    path = path or os.path.join(run_dir, 'execute_result.json')
    try:
        with open(path) as f:
            result = json.load(f)
    except (OSError, ValueError):
        return None
    return result if isinstance(result, dict) else None


def build_parser():
    """The command line, standard library only: --help answers before the heavy imports."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('run_dir')
    parser.add_argument('--window', type=float, default=2.0,
                        help='s of sim time after the first touchdown that must be clean')
    parser.add_argument('--motion-index', type=int, default=None,
                        help='motion of a sequence (0 = the first take-off; default the last)')
    parser.add_argument('--result', default='', help="execute_motion.py's result file")
    parser.add_argument('--report', default='', help='report path (default DIR/report.json)')
    return parser


def main():
    args = build_parser().parse_args()
    from humanoid_actuators import load_default_model
    from humanoid_recording.evaluation import BagError, evaluate_bag, outcome_line
    bag = os.path.join(args.run_dir, 'bag')
    result = read_execute_result(args.run_dir, args.result)
    # The motion's name when neither the bag nor the result names it: the run folder's.
    motion = RUN_SUFFIX.sub('', os.path.basename(os.path.normpath(args.run_dir)))
    try:
        evaluation = evaluate_bag(bag, load_default_model(), args.window, args.motion_index)
    except (BagError, ValueError) as error:
        print(f'evaluate: {error}', file=sys.stderr)
        print(f'{outcome_line(None, result, motion)}; {args.run_dir}')
        return 2
    report = evaluation.as_dict()
    if result is not None:
        report['execute_result'] = result
    with open(args.report or os.path.join(args.run_dir, 'report.json'), 'w') as f:
        json.dump(report, f, indent=2, sort_keys=True)
    fig = evaluation.figures
    line = outcome_line(evaluation, result, motion)
    if fig.get('liftoff_time_s') is not None or evaluation.success:
        line += (f', plan {fig.get("plan_solve_time_s", float("nan")):.2f} s, '
                 f'RTF {fig.get("real_time_factor") or float("nan"):.2f}')
    print(f'{line}; {args.run_dir}')
    return 0 if evaluation.success else 1


if __name__ == '__main__':
    sys.exit(main())
