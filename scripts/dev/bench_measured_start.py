#!/usr/bin/env -S python3 -B
"""Time plans from measured stances: the stances a sequence's bag holds, every motion asked.

Usage: scripts/dev/bench_measured_start.py BAG [--motions a,b] [--json PATH]

BAG: a run's bag (e.g. scripts/run_sequence.sh's DIR/bag). Its stances are the robot states at
the stamps of the plans the phase manager executed (the /motion_plan messages in sim time).
Per motion: its default request from the stand pose first (as a sequence's first motion, or a
user's earlier run, leaves it in the plan cache), then the same request from each stance, as
the planner node solves it (warm started from that stand-pose solution). Prints one JSON record
per solve (CPU and wall time of the call, iterations, cost, worst exact torque ratio), then a
table. Run on an otherwise idle machine; the first solve from a stance pays the warm solver's
build.
"""
import _env  # noqa: F401  (first: re-runs this script under scripts/env.sh if needed)
import argparse
import json
import sys
import time

FLAT = ('backflip', 'frontflip', 'spin180', 'forward_jump', 'lateral_jump', 'vertical_jump')


def stances(bag_path):
    """[(sim time, base position, base quaternion xyzw, joint positions)] of the bag."""
    import numpy as np

    from humanoid_description import graph
    from humanoid_description.robot_state import stamp_seconds, vec3
    from humanoid_recording.bag_reader import read_bag
    series = read_bag(bag_path, topics=[graph.ROBOT_STATE, graph.MOTION_PLAN])
    states = series[graph.ROBOT_STATE]
    times = states.publish_time_s
    found = []
    for plan in series[graph.MOTION_PLAN].messages:
        stamp = stamp_seconds(plan.header.stamp)
        # The executed plans are stamped in sim time, inside the states' span; the planner's
        # own copies carry its wall clock.
        if not times.size or not times[0] <= stamp <= times[-1]:
            continue
        state = states.messages[int(np.searchsorted(times, stamp, side='right')) - 1]
        orientation = state.base_pose.orientation
        found.append((stamp, vec3(state.base_pose.position),
                      [orientation.x, orientation.y, orientation.z, orientation.w],
                      list(state.joint_position)))
    return found


def record_of(motion, start, plan, cpu, wall):
    stats = plan.stats
    return {'motion': motion, 'start': start, 'success': bool(stats.success),
            'status': stats.solver_status, 'cpu_time_s': round(cpu, 3),
            'wall_time_s': round(wall, 3), 'iterations': int(stats.iterations),
            'warm_started': stats.warm_started_from is not None,
            'cost': round(float(sum(stats.cost_terms.values())), 4),
            'max_torque_ratio': round(float(stats.max_torque_ratio), 4)}


def build_parser():
    """The command line, standard library only: --help answers before the heavy imports."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('bag', help="a run's bag folder")
    parser.add_argument('--motions', default=','.join(FLAT),
                        help='comma-separated flat-scene motions')
    parser.add_argument('--json', default=None, metavar='PATH',
                        help='write the records to this file')
    return parser


def main(argv=None):
    parser = build_parser()
    args = parser.parse_args(argv)
    found = stances(args.bag)
    if not found:
        parser.error(f'{args.bag}: no plan executed in sim time, so no stance to start from')
    from humanoid_planner.planner import Planner, PlannerSettings
    planner = Planner(PlannerSettings())      # config/planner.yaml's
    records = []
    for motion in [m for m in args.motions.split(',') if m]:
        if motion not in planner.library.names():
            parser.error(f'unknown motion {motion!r}; motions: {planner.library.names()}')
        for start in ['stand'] + found:
            cpu, wall = time.process_time(), time.perf_counter()
            plan = planner.plan(motion, use_cache=False,
                                start=None if start == 'stand' else start[1:])
            label = 'stand' if start == 'stand' else f'{start[0]:.2f}'
            records.append(record_of(motion, label, plan, time.process_time() - cpu,
                                     time.perf_counter() - wall))
            print(json.dumps(records[-1]), flush=True)
    print()
    print(f'{"motion":<14} {"start (sim s)":>13} {"CPU s":>7} {"iter":>5} {"warm":>5} '
          f'{"cost":>10} {"tau":>6}')
    for r in records:
        print(f'{r["motion"]:<14} {r["start"]:>13} {r["cpu_time_s"]:>7.2f} '
              f'{r["iterations"]:>5d} {str(r["warm_started"]):>5} {r["cost"]:>10.3f} '
              f'{r["max_torque_ratio"]:>6.3f}{"" if r["success"] else " FAILED"}')
    if args.json:
        with open(args.json, 'w', encoding='utf-8') as stream:
            json.dump(records, stream, indent=2)
    return 0 if all(r['success'] for r in records) else 1


if __name__ == '__main__':
    sys.exit(main())
