#!/usr/bin/env -S python3 -B
"""Print what each run's take-off left with and what its touchdown handed the landing.

usage: scripts/dev/flight_table.py DIR [DIR ...]
DIR is a run folder (holding bag/) or a campaign folder of them (scripts/robustness.sh, or any
folder whose sub-folders hold bag/). One row per run, from its bag alone: the outcome
(report.json, when there), the flight's duration, the lift-off CoM v_z and the angular
momentum about the plan's main axis, each beside the plan's, and the impact's capture point x
from the feet (humanoid_recording.report.physics.touchdown_momentum) beside the plan's. No
renders: ~1 s per run.
Exit 2 when no run is found.
"""
import _env  # noqa: F401  (first: re-runs this script under scripts/env.sh if needed)
import argparse
import json
import os
import sys

from humanoid_description import graph      # the names (its QoS functions import rclpy)

HEADER = (f'{"run":34s} {"outcome":8s} {"flight s":>15s} {"lift-off v_z m/s":>17s} '
          f'{"L kg m^2/s":>17s} {"capture x m":>17s}')


def run_folders(paths):
    """The run folders (holding bag/) named by paths or inside them, in name order."""
    runs = []
    for path in paths:
        if os.path.isdir(os.path.join(path, 'bag')):
            runs.append(path)
        elif os.path.isdir(path):
            runs += sorted(os.path.join(path, name) for name in os.listdir(path)
                           if os.path.isdir(os.path.join(path, name, 'bag')))
    return runs


def outcome(run_dir):
    try:
        with open(os.path.join(run_dir, 'report.json'), encoding='utf-8') as stream:
            return 'success' if json.load(stream).get('success') else 'failed'
    except (OSError, ValueError):
        return '-'


def pair(measured, planned, digits):
    import numpy as np
    if measured is None or not np.isfinite(measured):
        return f'{"-":>8s} {planned:+.{digits}f}'.rjust(17)
    return f'{measured:+8.{digits}f} {planned:+.{digits}f}'.rjust(17)


def row(run_dir, pin_model):
    """One table row of a run folder."""
    import numpy as np

    from humanoid_recording.report.physics import (liftoff_momentum, state_arrays,
                                                   touchdown_momentum)
    from humanoid_recording.report.run_data import load_run
    run = load_run(os.path.join(run_dir, 'bag'))
    if not run.has(graph.ROBOT_STATE) or run.plan is None:
        return f'{os.path.basename(run_dir):34s} no /robot_state or /motion_plan'
    states = state_arrays(run)
    liftoff = liftoff_momentum(run, states, pin_model)
    touchdown = touchdown_momentum(run, states, pin_model)
    cells = [f'{os.path.basename(os.path.normpath(run_dir)):34s} {outcome(run_dir):8s}']
    if liftoff is None:
        return cells[0] + ' no lift-off'
    axis = int(np.argmax(np.abs(liftoff.planned_angular_momentum)))
    flight = liftoff.flight_duration
    cells.append(f'{"-" if flight is None else f"{flight:.3f}":>8s} '
                 f'{liftoff.planned_flight_duration:.3f}'.rjust(15))
    cells.append(pair(liftoff.com_velocity[2], liftoff.planned_com_velocity[2], 3))
    cells.append(pair(liftoff.angular_momentum[axis], liftoff.planned_angular_momentum[axis],
                      2))
    if touchdown is not None:
        cells.append(pair(touchdown.capture_point[0], touchdown.planned_capture_point[0], 3))
    return ' '.join(cells)


def build_parser():
    """The command line, standard library only: --help answers before the heavy imports."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('dirs', nargs='+', help='run folders or campaign folders')
    return parser


def main(argv=None):
    args = build_parser().parse_args(argv)
    runs = run_folders(args.dirs)
    if not runs:
        print('flight_table: no run folder (holding bag/) in ' + ', '.join(args.dirs),
              file=sys.stderr)
        return 2
    from humanoid_description.model import load_pinocchio_model
    from humanoid_recording.bag_reader import BagError
    pin_model = load_pinocchio_model()
    print(HEADER + '   (each: measured, plan)')
    for run_dir in runs:
        try:
            print(row(run_dir, pin_model), flush=True)
        except BagError as error:
            print(f'{os.path.basename(run_dir):34s} not a bag: {error}', flush=True)
    return 0


if __name__ == '__main__':
    sys.exit(main())
