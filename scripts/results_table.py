#!/usr/bin/env -S python3 -B
"""Print the results table (markdown) of campaign or run folders, stamped with commit and date.

usage: scripts/results_table.py FOLDER... [--write FILE]... [--note TEXT]
FOLDER: a campaign folder of scripts/robustness.sh (its <motion>_seed<N>/ trials) or a run
folder of scripts/run_motion.sh (its report.json). One row per motion: trials, successes,
landing error, rotation, tilt after touchdown, plan solve time, real-time factor; the caption
says how many trials of which kind, at which commit, on which date. --write FILE rewrites the
block between FILE's results-table markers (README.md, docs/results.md) with the table;
--note TEXT is added to the caption (e.g. what else loaded the machine).
Exit 2 when a folder holds no run or FILE has no marked block. Reads the folders only.
"""
import _env  # noqa: F401  (first: re-runs this script under scripts/env.sh if needed)
import argparse
import subprocess
import sys


def head_commit(root):
    """The checkout's commit, '-dirty' when it has uncommitted changes ('unknown' without git)."""
    try:
        commit = subprocess.run(['git', '-C', root, 'rev-parse', '--short', 'HEAD'],
                                capture_output=True, text=True, check=True).stdout.strip()
        dirty = subprocess.run(['git', '-C', root, 'status', '--porcelain', '--untracked-files=no'],
                               capture_output=True, text=True, check=True).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return 'unknown'
    return commit + ('-dirty' if dirty else '')


def build_parser():
    """The command line, standard library only: --help answers before the heavy imports."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('folders', nargs='+', metavar='FOLDER')
    parser.add_argument('--write', action='append', default=[], metavar='FILE',
                        help='rewrite the marked results block of FILE (may be repeated)')
    parser.add_argument('--note', default='', help='a sentence added to the caption')
    return parser


def main(argv=None):
    args = build_parser().parse_args(argv)
    from humanoid_recording.results import (block, caption, format_markdown, read_runs,
                                            replace_block, summarize)
    try:
        runs = read_runs(args.folders)
    except ValueError as error:
        print(f'results_table: {error}', file=sys.stderr)
        return 2
    text_caption = caption(runs, head_commit(_env.ROOT))
    if args.note:
        text_caption += ' ' + args.note.strip()
    table = format_markdown(summarize(runs), text_caption)
    for path in args.write:
        try:
            with open(path, encoding='utf-8') as stream:
                text = replace_block(stream.read(), table)
        except (OSError, ValueError) as error:
            print(f'results_table: {path}: {error}', file=sys.stderr)
            return 2
        with open(path, 'w', encoding='utf-8') as stream:
            stream.write(text)
    print(block(table))
    return 0


if __name__ == '__main__':
    sys.exit(main())
