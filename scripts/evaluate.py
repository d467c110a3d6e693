#!/usr/bin/env python3
"""Evaluate a motion run from its bag alone: writes DIR/report.json, prints one line.

usage: scripts/evaluate.py DIR   (DIR holds bag/; exit 0 only if the motion succeeded)
"""
import argparse
import json
import os
import sys

from humanoid_actuators import load_default_model
from humanoid_recording.evaluation import BagError, evaluate_bag


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('run_dir')
    parser.add_argument('--window', type=float, default=2.0,
                        help='s of sim time after the first touchdown that must be clean')
    args = parser.parse_args()
    bag = os.path.join(args.run_dir, 'bag')
    try:
        evaluation = evaluate_bag(bag, load_default_model(), args.window)
    except BagError as error:
        print(f'evaluate: {error}', file=sys.stderr)
        return 2
    report = evaluation.as_dict()
    extra = os.path.join(args.run_dir, 'execute_result.json')
    if os.path.exists(extra):
        with open(extra) as f:
            report['execute_result'] = json.load(f)
    with open(os.path.join(args.run_dir, 'report.json'), 'w') as f:
        json.dump(report, f, indent=2, sort_keys=True)
    fig = evaluation.figures
    print(f'{evaluation.summary()}, plan {fig.get("plan_solve_time_s", float("nan")):.2f} s, '
          f'RTF {fig.get("real_time_factor") or float("nan"):.2f}; {args.run_dir}')
    return 0 if evaluation.success else 1


if __name__ == '__main__':
    sys.exit(main())
