#!/usr/bin/env -S python3 -B
"""See a run: plots, pictures and a video of a motion run from its bag alone.

usage: scripts/report.py DIR [--bag BAG] [--out OUT] [--no-video] [--frame-size WxH]
                         [--video-size WxH] [--fps N] [--motion-index K]
Reads DIR/bag/ (or BAG), writes DIR/report/ (or OUT): index.html, torque.png,
tracking_joints.png, tracking_centroidal.png, timeline.png, keyframes.png, landing.png, run.mp4;
shows DIR/report.json (scripts/evaluate.py) when present. Missing topics: the plots that can be
made are, one line on stderr names the rest. --motion-index K: motion K of a sequence run
(scripts/run_sequence.sh), shown with DIR/report_K_*.json. Exit 0; 2 when the bag is not a bag
or has no motion K.
"""
import _env  # noqa: F401  (first: re-runs this script under scripts/env.sh if needed)
import argparse
import glob
import os
import sys


def size(text):
    """'WxH' -> (W, H)."""
    try:
        width, height = (int(v) for v in text.lower().split('x'))
    except ValueError:
        raise argparse.ArgumentTypeError(f'{text!r} is not WIDTHxHEIGHT') from None
    if not (16 <= width <= 4096 and 16 <= height <= 4096):
        raise argparse.ArgumentTypeError(f'{text!r}: sizes must be 16..4096 pixels')
    return width, height


def build_parser():
    """The command line, standard library only: --help answers before the heavy imports."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('run_dir', help='run folder holding bag/ (and report.json)')
    parser.add_argument('--bag', help='bag folder or .mcap file (default DIR/bag)')
    parser.add_argument('--out', help='output folder (default DIR/report)')
    parser.add_argument('--no-video', action='store_true', help='skip run.mp4 (faster)')
    parser.add_argument('--motion-index', type=int,
                        help='motion K (from 0) of a sequence run (scripts/run_sequence.sh): '
                             'its take-off to the next, with its own plan and report_K_*.json '
                             '(default: the first take-off of the bag, with DIR/report.json)')
    parser.add_argument('--frame-size', type=size, default=(320, 400),
                        help='one keyframe render, WxH (default 320x400)')
    parser.add_argument('--video-size', type=size, default=(480, 360),
                        help='video frames, WxH (default 480x360)')
    parser.add_argument('--fps', type=float, default=30.0, help='video frame rate (default 30)')
    return parser


def main(argv=None):
    parser = build_parser()
    args = parser.parse_args(argv)
    bag = args.bag or os.path.join(args.run_dir, 'bag')
    out = args.out or os.path.join(args.run_dir, 'report')
    if not 1.0 <= args.fps <= 120.0:
        parser.error('--fps must be in 1..120')
    from humanoid_recording.bag_reader import BagError
    from humanoid_recording.run_report import write_report
    report_json = os.path.join(args.run_dir, 'report.json')
    if args.motion_index is not None:
        found = sorted(glob.glob(os.path.join(args.run_dir, f'report_{args.motion_index}_*.json')))
        report_json = found[0] if found else None
    try:
        report = write_report(bag, out, report_json=report_json,
                              frame_size=args.frame_size, video_size=args.video_size,
                              fps=args.fps, video=not args.no_video,
                              motion_index=args.motion_index)
    except (BagError, ValueError) as error:
        print(f'report: {error}', file=sys.stderr)
        return 2
    line = report.missing_line()
    if line:
        print(line, file=sys.stderr)
    for note in report.notes:
        print(f'report: note: {note}')
    if report.liftoff is not None:
        print(f'report: {report.liftoff.summary()}')
    if report.touchdown is not None:
        print(f'report: {report.touchdown.summary()}')
    made = [n for n in report.files if n != 'index.html']
    print(f'report: {os.path.join(out, "index.html")} ({len(made)} files: {", ".join(made)})')
    return 0


if __name__ == '__main__':
    sys.exit(main())
