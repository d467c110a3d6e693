#!/usr/bin/env -S python3 -B
"""Table III of a planner benchmark run: KD and AAKD beside the paper's solve times.

usage: scripts/dev/report_planner_table.py JSON OUTDIR
JSON: the records of scripts/dev/bench_planner.py --json PATH. Writes OUTDIR/table.md and
OUTDIR/table.html, prints the markdown. Exit 2 when JSON is not a list of benchmark records.
"""
import _env  # noqa: F401  (first: re-runs this script under scripts/env.sh if needed)
import argparse
import sys


def build_parser():
    """The command line, standard library only: --help answers before the heavy imports."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('json', help='records of scripts/dev/bench_planner.py --json')
    parser.add_argument('out_dir', help='folder for table.md and table.html')
    return parser


def main(argv=None):
    args = build_parser().parse_args(argv)
    from humanoid_recording.report.planner_table import write_planner_table
    try:
        files = write_planner_table(args.json, args.out_dir)
    except ValueError as error:
        print(f'report_planner_table: {error}', file=sys.stderr)
        return 2
    print(files['table.md'].read_text(encoding='utf-8'), end='')
    print(f'wrote {files["table.md"]} and {files["table.html"]}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
