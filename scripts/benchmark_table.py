#!/usr/bin/env -S python3 -B
"""Print and save the benchmark table of a robustness campaign folder (scripts/robustness.sh).

usage: scripts/benchmark_table.py DIR [--title TEXT]
Reads DIR/<motion>_seed<N>/report.json (+ wall_time.json), prints per motion the success rate,
the wall time of a whole run, the plan's solve time, the real-time factor and the landing error,
and writes DIR/table.txt and DIR/benchmark.json. Exit 2 if DIR holds no trial.
"""
import _env  # noqa: F401  (first: re-runs this script under scripts/env.sh if needed)
import argparse
import json
import os
import sys


def build_parser():
    """The command line, standard library only: --help answers before the heavy imports."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('folder')
    parser.add_argument('--title', default='robustness campaign')
    return parser


def main():
    args = build_parser().parse_args()
    from humanoid_recording.campaign import (campaign_document, format_table, read_campaign,
                                             summarize)
    if not os.path.isdir(args.folder):
        print(f'benchmark_table: no folder {args.folder}', file=sys.stderr)
        return 2
    trials = read_campaign(args.folder)
    if not trials:
        print(f'benchmark_table: no <motion>_seed<N> trial in {args.folder}', file=sys.stderr)
        return 2
    summaries = summarize(trials)
    table = format_table(summaries, args.title)
    print(table)
    with open(os.path.join(args.folder, 'table.txt'), 'w', encoding='utf-8') as stream:
        stream.write(table + '\n')
    with open(os.path.join(args.folder, 'benchmark.json'), 'w', encoding='utf-8') as stream:
        json.dump(campaign_document(trials, summaries), stream, indent=2)
    return 0


if __name__ == '__main__':
    sys.exit(main())
