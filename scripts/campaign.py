#!/usr/bin/env -S python3 -B
"""Campaigns: a grid over motions' parameters times perturbed seeds, each trial a Ray task.

Each trial is one run of scripts/run_motion.sh (the whole graph, on a ROS domain id of its own:
scripts/start.sh takes the first free one on its host) or, with --closed-loop, of
scripts/dev/closed_loop.py, in its own run folder OUT/<trial>/; the task returns the figures of
the trial's report.json (judged from its bag), and this script gathers them into one table
(one line per grid point: successes, landing error, rotation, tilt, plan time, wall time) and
OUT/campaign.json (every trial, every grid point). OUT/campaign.txt holds the table.

Local by default: a Ray instance in this process with --parallel trials at once. On a Ray
cluster with --address (``auto``: the cluster ``ray start --head`` started on this host;
``HOST:6379``; ``ray://HOST:10001``): every node runs as many trials at once as the CPUs it
was started with (``ray start --num-cpus N``); each node needs this repository set up at the
same path (or --remote-root), see docs/campaigns.md.

Each grid point is planned once, first (a task; the planner node's settings and plan cache),
and its plan is handed to the trials, which put it in their node's plan cache: no trial plans
again, on any node. A grid point whose plan fails is not run: its trials count as failures.

usage: scripts/campaign.py MOTION [MOTION...] [--grid default|ends|ends-mid|N] [--seeds N]
           [--first-seed S] [--no-perturb] [--closed-loop [--latency P,M]] [--parallel N]
           [--address ADDR]
           [--param MOTION.NAME=V1,V2,...]... [--out DIR] [--timeout S] [--dry-run]
  --grid: default (each motion's default parameters), ends (each range's two ends), ends-mid
          (both ends, the middle and the default), N (N values evenly over each range); grid
          points are the product over a motion's parameters
  --seeds: trials per grid point, seeds S..S+N-1 (default 10 from 1); perturbed unless
          --no-perturb (masses, friction, joint noise, contact jitter; config/sim.yaml)
  exit status: 0 if every trial succeeded, 1 if one failed, 2 for a bad request
"""
import _env  # noqa: F401  (first: re-runs this script under scripts/env.sh if needed)
import argparse
import json
import math
import os
import socket
import subprocess
import sys
import time

ROOT = os.path.abspath(os.path.join(os.path.dirname(__file__), '..'))
GRIDS = ('default', 'ends', 'ends-mid')


# ---- the grid --------------------------------------------------------------------------------


def range_values(spec, grid):
    """The values of one parameter (motions.ParameterSpec) on a grid, ascending, distinct."""
    low, high, default = spec.minimum, spec.maximum, spec.default
    if grid == 'default':
        values = [default]
    elif grid == 'ends':
        values = [low, high]
    elif grid == 'ends-mid':
        values = [low, 0.5 * (low + high), high, default]
    else:
        count = int(grid)
        if count < 1:
            raise ValueError(f'--grid {grid}: a number of values must be >= 1')
        values = [low] if count == 1 else [low + (high - low) * i / (count - 1)
                                           for i in range(count)]
    distinct = []
    for value in sorted(values):
        if not distinct or not math.isclose(value, distinct[-1], rel_tol=0.0, abs_tol=1e-9):
            distinct.append(float(value))
    return distinct


def parse_overrides(pairs):
    """{motion: {name: [values]}} from MOTION.NAME=V1,V2,... (ValueError if malformed)."""
    overrides = {}
    for pair in pairs:
        key, sep, text = pair.partition('=')
        motion, dot, name = key.partition('.')
        if not sep or not dot or not motion or not name or not text:
            raise ValueError(f'--param {pair!r}: expected MOTION.NAME=V1[,V2...]')
        try:
            values = [float(v) for v in text.split(',')]
        except ValueError:
            raise ValueError(f'--param {pair!r}: values must be numbers') from None
        overrides.setdefault(motion, {})[name] = values
    return overrides


def grid_points(library, motions, grid, overrides=None):
    """[(motion, ((name, value), ...)), ...]: every grid point of every motion. Grid 'default'
    gives each motion once with no parameter set (its defaults, as a plain run). Every point
    is checked against the motion's ranges (ValueError names the bad one)."""
    overrides = overrides or {}
    for motion in overrides:
        if motion not in motions:
            raise ValueError(f'--param names {motion}, which is not among the motions')
    points = []
    for motion in motions:
        spec = library.spec(motion)            # ValueError for an unknown motion
        mine = overrides.get(motion, {})
        for name in mine:
            if name not in spec.parameters:
                known = ', '.join(spec.parameters) or 'none'
                raise ValueError(f'{motion} has no parameter {name!r} (it has: {known})')
        axes = []
        for name, parameter in spec.parameters.items():
            if name in mine:
                axes.append([(name, float(v)) for v in mine[name]])
            elif grid != 'default':
                axes.append([(name, v) for v in range_values(parameter, grid)])
        combos = [()]
        for axis in axes:
            combos = [combo + (pair,) for combo in combos for pair in axis]
        for combo in combos:
            library.check_parameters(motion, [n for n, _ in combo], [v for _, v in combo])
            points.append((motion, combo))
    return points


def trial_plan(points, seeds):
    """The trials [(motion, parameters, seed), ...]: every point's first seed, then the rest
    (grid point by grid point)."""
    first = [(motion, parameters, seeds[0]) for motion, parameters in points]
    rest = [(motion, parameters, seed) for motion, parameters in points for seed in seeds[1:]]
    return first + rest


# ---- the tasks (run on any Ray node) ---------------------------------------------------------


def _cache_dir(root):
    chosen = os.environ.get('HUMANOID_PLAN_CACHE')
    if chosen is None:
        return os.path.join(root, 'build', 'plan_cache')
    return chosen


def _shell_env(root):
    """The environment of a trial: no ROS_DOMAIN_ID (start.sh takes a free one per graph)."""
    env = dict(os.environ)
    env.pop('ROS_DOMAIN_ID', None)
    env['HUMANOID_ROOT'] = root
    return env


def plan_point(root, motion, parameters):
    """Plan one grid point as the planner node would (its settings and plan cache); returns
    {success, status, solve_time_s, key, data}: the cache entry's name and bytes, for the
    trials to put in their node's cache."""
    command = ['bash', '-c', '. "$1/scripts/env.sh" && exec python3 "$1/scripts/campaign.py" '
               '--plan-point "$2"', 'campaign', root,
               json.dumps({'motion': motion, 'parameters': list(parameters)})]
    result = subprocess.run(command, capture_output=True, text=True, env=_shell_env(root))
    lines = [line for line in result.stdout.splitlines() if line.startswith('{')]
    if result.returncode != 0 or not lines:
        return {'success': False, 'status': f'planning failed: {result.stderr[-500:]}',
                'solve_time_s': math.nan, 'key': '', 'data': b''}
    answer = json.loads(lines[-1])
    data = b''
    if answer['success'] and answer.get('path'):
        with open(answer['path'], 'rb') as stream:
            data = stream.read()
    answer['data'] = data
    answer['host'] = _where()
    return answer


def _where():
    """'host/node': this host and the first 8 hex digits of the Ray node running the task
    (two Ray nodes may share a host)."""
    try:
        import ray
        node = ray.get_runtime_context().get_node_id()[:8]
    except Exception:  # noqa: BLE001 - outside Ray
        node = 'local'
    return f'{socket.gethostname()}/{node}'


def run_trial(root, out, motion, parameters, seed, perturb, closed_loop, timeout_s, plan):
    """One trial in OUT/<trial>/ (log OUT/<trial>.log); returns its summary: the report.json
    figures, wall time, host, ROS domain id, exit status. closed_loop: None (the graph) or
    closed_loop.py's extra arguments (a list, maybe empty)."""
    import signal
    sys.path.insert(0, os.path.join(root, 'src', 'humanoid_recording'))
    from humanoid_recording.campaign import trial_name
    name = trial_name(motion, parameters, seed)
    run_dir = os.path.join(out, name)
    os.makedirs(out, exist_ok=True)
    cache = _cache_dir(root)
    if plan and plan.get('key') and plan.get('data') and cache:
        entry = os.path.join(cache, f'{plan["key"]}.pkl')
        if not os.path.exists(entry):
            os.makedirs(cache, exist_ok=True)
            temporary = f'{entry}.{os.getpid()}.tmp'
            with open(temporary, 'wb') as stream:
                stream.write(plan['data'])
            os.replace(temporary, entry)
    if closed_loop is not None:
        inner = ['python3', os.path.join(root, 'scripts', 'dev', 'closed_loop.py'), motion,
                 '--out', run_dir, '--seed', str(seed), '--plan-cache', cache, *closed_loop]
        inner += ['--perturb'] if perturb else []
        for pname, value in parameters:
            inner += ['--param', f'{pname}={value!r}']
        command = ['bash', '-c', '. "$0/scripts/env.sh" && exec "$@"', root, *inner]
    else:
        command = [os.path.join(root, 'scripts', 'run_motion.sh'), motion, '--out', run_dir,
                   '--seed', str(seed), '--no-report']
        command += ['--perturb'] if perturb else []
        for pname, value in parameters:
            command += [f'--{pname}', repr(value)]
    start = time.monotonic()
    note = ''
    with open(os.path.join(out, f'{name}.log'), 'w') as log:
        process = subprocess.Popen(command, stdout=log, stderr=subprocess.STDOUT,
                                   env=_shell_env(root), start_new_session=True)
        try:
            status = process.wait(timeout=timeout_s)
        except subprocess.TimeoutExpired:
            note = f'timed out after {timeout_s:g} s'
            os.killpg(process.pid, signal.SIGTERM)     # run_motion.sh stops its graph
            try:
                process.wait(timeout=15.0)
            except subprocess.TimeoutExpired:
                pass
            try:
                os.killpg(process.pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
            status = process.wait()
    wall = time.monotonic() - start

    def read(path):
        try:
            with open(path) as stream:
                return json.load(stream)
        except (OSError, ValueError):
            return None

    report = read(os.path.join(run_dir, 'report.json'))
    run_wall = read(os.path.join(run_dir, 'wall_time.json'))     # run_motion.sh's
    try:
        with open(os.path.join(run_dir, 'domain_id')) as stream:
            domain_id = int(stream.read().strip())
    except (OSError, ValueError):
        domain_id = -1
    if report is None and not note:
        with open(os.path.join(out, f'{name}.log'), errors='replace') as stream:
            tail = [line.strip() for line in stream.read().splitlines() if line.strip()]
        note = tail[-1][:300] if tail else f'exit status {status}, no report.json'
    return {'motion': motion, 'parameters': [list(p) for p in parameters], 'seed': seed,
            'name': name, 'returncode': status, 'report': report, 'wall_time_s': wall,
            'run_wall': run_wall, 'host': _where(), 'domain_id': domain_id,
            'run_dir': run_dir, 'note': note}


# ---- the driver -----------------------------------------------------------------------------


def _plan_point_main(argument):
    """--plan-point JSON: plan one point with the node's settings into the node's plan cache;
    print one JSON line (success, status, solve_time_s, key, path)."""
    from humanoid_planner.plan_cache import PlanCache
    from humanoid_planner.planner import Planner, PlannerSettings
    request = json.loads(argument)
    names = [name for name, _ in request['parameters']]
    values = [float(value) for _, value in request['parameters']]
    cache = _cache_dir(ROOT)
    # PlannerSettings(): config/planner.yaml's, the node's own (so the cached plan is the
    # graph's plan for the same request).
    planner = Planner(PlannerSettings(), plan_cache=PlanCache(cache) if cache else None)
    plan = planner.plan(request['motion'], 'aakd', names, values)
    stats = plan.stats
    answer = {'success': bool(stats.success), 'status': str(stats.solver_status),
              'solve_time_s': float(stats.solve_time_s), 'from_cache': bool(stats.from_cache),
              'key': '', 'path': ''}
    if stats.success and cache:
        task, mode = planner.validate(request['motion'], 'aakd', names, values)
        key = planner._disk_key(task, mode)
        path = os.path.join(planner.plan_cache.directory, f'{key}.pkl')
        if os.path.exists(path):
            answer.update(key=key, path=path)
    print(json.dumps(answer))
    return 0


def parse_args(argv):
    parser = argparse.ArgumentParser(
        description=__doc__.splitlines()[0],
        formatter_class=argparse.RawDescriptionHelpFormatter,
        epilog='\n'.join(__doc__.splitlines()[22:]))
    parser.add_argument('motions', nargs='*', metavar='MOTION')
    parser.add_argument('--grid', default='default',
                        help='default | ends | ends-mid | N (default: default)')
    parser.add_argument('--seeds', type=int, default=10)
    parser.add_argument('--first-seed', type=int, default=1)
    parser.add_argument('--no-perturb', action='store_true')
    parser.add_argument('--closed-loop', action='store_true',
                        help='each trial through scripts/dev/closed_loop.py instead of the graph')
    parser.add_argument('--latency', default='', metavar='PHASE,MPC',
                        help="with --closed-loop: the graph's latencies in ticks, a phase "
                             "switch's and an MPC solution's (closed_loop.py's defaults: 1,2)")
    parser.add_argument('--parallel', type=int, default=0,
                        help='local mode: trials at once (default: CPUs / 2 for graph trials, '
                             'the CPUs for closed-loop ones)')
    parser.add_argument('--address', default='',
                        help="a Ray cluster: 'auto', HOST:PORT or ray://HOST:PORT")
    parser.add_argument('--remote-root', default='',
                        help='the repository on the cluster nodes (default: this one)')
    parser.add_argument('--param', action='append', default=[],
                        metavar='MOTION.NAME=V1,V2', help='explicit values of a parameter')
    parser.add_argument('--out', default='')
    parser.add_argument('--timeout', type=float, default=1800.0,
                        help='s per trial before it is stopped (a failure)')
    parser.add_argument('--title', default='')
    parser.add_argument('--dry-run', action='store_true',
                        help='print the grid points and trials, run nothing')
    parser.add_argument('--plan-point', default='', help=argparse.SUPPRESS)
    return parser.parse_args(argv)


def closed_loop_arguments(closed_loop, latency):
    """closed_loop.py's extra arguments of a campaign (None: graph trials) from --latency."""
    if not latency:
        return [] if closed_loop else None
    if not closed_loop:
        raise ValueError('--latency is for closed-loop trials (--closed-loop)')
    parts = latency.split(',')
    if len(parts) != 2 or not all(p.strip().isdigit() for p in parts):
        raise ValueError(f'--latency {latency!r}: two whole numbers of ticks, PHASE,MPC')
    phase, mpc = (int(p) for p in parts)
    return ['--phase-delay', str(phase), '--mpc-delay', str(mpc)]


def default_parallel(closed_loop, cpus=None):
    """Trials at once on this machine: a graph uses about two CPUs, a closed loop one."""
    cpus = cpus or os.cpu_count() or 1
    return max(1, cpus if closed_loop else cpus // 2)


def main(argv=None):
    argv = sys.argv[1:] if argv is None else argv
    args = parse_args(argv)
    if os.environ.get('HUMANOID_ROOT') != ROOT:        # the venv and the packages first
        os.execvp('bash', ['bash', '-c', '. "$0/scripts/env.sh" && exec python3 '
                           '"$0/scripts/campaign.py" "$@"', ROOT, *argv])
    if args.plan_point:
        return _plan_point_main(args.plan_point)
    sys.path.insert(0, os.path.join(ROOT, 'src', 'humanoid_recording'))
    from humanoid_planner.motions import MotionLibrary
    from humanoid_recording.campaign import (format_grid_table, grid_document, grid_trial,
                                             summarize_grid, trial_name)
    if not args.motions:
        print('campaign: name at least one motion', file=sys.stderr)
        return 2
    if args.grid not in GRIDS and not args.grid.isdigit():
        print(f'campaign: --grid must be one of {", ".join(GRIDS)} or a number',
              file=sys.stderr)
        return 2
    if args.seeds < 1 or args.parallel < 0 or args.timeout <= 0.0:
        print('campaign: --seeds must be >= 1, --parallel >= 0, --timeout > 0', file=sys.stderr)
        return 2
    try:
        points = grid_points(MotionLibrary.from_yaml(), args.motions, args.grid,
                             parse_overrides(args.param))
    except ValueError as error:
        print(f'campaign: {error}', file=sys.stderr)
        return 2
    try:
        loop_args = closed_loop_arguments(args.closed_loop, args.latency)
    except ValueError as error:
        print(f'campaign: {error}', file=sys.stderr)
        return 2
    seeds = list(range(args.first_seed, args.first_seed + args.seeds))
    trials = trial_plan(points, seeds)
    perturb = not args.no_perturb
    kind = 'closed loop (scripts/dev/closed_loop.py)' if args.closed_loop else 'graph'
    if args.latency:
        kind += f', latencies {args.latency} ticks'
    out = os.path.abspath(args.out or os.path.join(
        ROOT, 'runs', f'campaign_{time.strftime("%Y%m%d_%H%M%S")}'))
    if args.dry_run:
        for motion, parameters, seed in trials:
            print(trial_name(motion, parameters, seed))
        print(f'{len(points)} grid points x {len(seeds)} seeds = {len(trials)} trials ({kind})')
        return 0
    os.makedirs(out, exist_ok=True)
    setup = subprocess.run([os.path.join(ROOT, 'scripts', 'setup.sh')], capture_output=True,
                           text=True)          # once here, so that no trial builds
    if setup.returncode != 0:
        print(f'campaign: set-up failed:\n{setup.stdout[-2000:]}{setup.stderr[-2000:]}',
              file=sys.stderr)
        return 1
    os.environ.setdefault('RAY_USAGE_STATS_ENABLED', '0')
    import ray
    root = os.path.abspath(args.remote_root or ROOT)
    if args.address:
        ray.init(address=args.address, log_to_driver=False)
        where = f'Ray cluster {args.address}'
    else:
        parallel = args.parallel or default_parallel(args.closed_loop)
        ray.init(num_cpus=parallel, include_dashboard=False, log_to_driver=False,
                 object_store_memory=200 * 1024 * 1024)
        where = f'local Ray, {parallel} at once'
    slots = int(ray.cluster_resources().get('CPU', 1))
    nodes = sum(1 for node in ray.nodes() if node.get('Alive'))
    title = args.title or (f'campaign: {len(points)} grid points x {len(seeds)} '
                           f'{"perturbed " if perturb else ""}seeds, {kind}, {where}')
    print(f'{title}\n  {len(trials)} trials on {nodes} Ray node(s), {slots} at once; '
          f'runs in {out}', flush=True)
    started = time.monotonic()
    plan_task = ray.remote(num_cpus=1, max_retries=0)(plan_point)
    trial_task = ray.remote(num_cpus=1, max_retries=0)(run_trial)
    plans = {point: plan_task.remote(root, *point) for point in points}
    planned = {}
    for point, ref in plans.items():
        planned[point] = ray.get(ref)
        answer = planned[point]
        source = 'cache' if answer.get('from_cache') else 'solved'
        print(f'  plan {point[0]} {dict(point[1]) or ""}: '
              f'{"ok" if answer["success"] else "FAILED"} ({source}, '
              f'{answer.get("solve_time_s", math.nan):.1f} s solve) {answer["status"]}',
              flush=True)
    plan_refs = {point: ray.put({k: v for k, v in answer.items()})
                 for point, answer in planned.items()}
    pending = {}
    results = []
    for motion, parameters, seed in trials:
        point = (motion, parameters)
        if not planned[point]['success']:
            results.append({'motion': motion, 'parameters': [list(p) for p in parameters],
                            'seed': seed, 'name': trial_name(motion, parameters, seed),
                            'returncode': None, 'report': None, 'wall_time_s': math.nan,
                            'host': '', 'domain_id': -1, 'run_dir': '',
                            'note': f'not run: the plan failed ({planned[point]["status"]})'})
            continue
        ref = trial_task.remote(root, out, motion, parameters, seed, perturb, loop_args,
                                args.timeout, plan_refs[point])
        pending[ref] = (motion, parameters, seed)
    while pending:
        done, _ = ray.wait(list(pending), num_returns=1)
        for ref in done:
            motion, parameters, seed = pending.pop(ref)
            try:
                result = ray.get(ref)
            except Exception as error:  # noqa: BLE001 - a lost task is a failed trial
                result = {'motion': motion, 'parameters': [list(p) for p in parameters],
                          'seed': seed, 'name': trial_name(motion, parameters, seed),
                          'returncode': None, 'report': None, 'wall_time_s': math.nan,
                          'host': '', 'domain_id': -1, 'run_dir': '',
                          'note': f'task failed: {type(error).__name__}: {error}'[:300]}
            results.append(result)
            report = result['report']
            local = os.path.join(out, result['name'], 'report.json')
            if report is not None and not os.path.exists(local):     # ran on another node
                os.makedirs(os.path.dirname(local), exist_ok=True)
                with open(local, 'w') as stream:
                    json.dump(report, stream, indent=2, sort_keys=True)
                if result.get('run_wall') is not None:
                    with open(os.path.join(os.path.dirname(local), 'wall_time.json'),
                              'w') as stream:
                        json.dump(result['run_wall'], stream)
            outcome = ('success' if report and report.get('success') is True
                       else f'failed ({result["note"] or "see its report"})')
            domain = ('no graph' if args.closed_loop
                      else f'ROS domain {result["domain_id"]}')
            print(f'  [{len(results)}/{len(trials)}] {result["name"]}: {outcome} '
                  f'({result["wall_time_s"]:.0f} s, {result["host"]}, {domain})', flush=True)
    wall = time.monotonic() - started
    ray.shutdown()
    order = {(m, p, s): i for i, (m, p, s) in enumerate(trials)}
    gathered = []
    for result in results:
        parameters = tuple((n, float(v)) for n, v in result['parameters'])
        gathered.append((order[(result['motion'], parameters, result['seed'])], grid_trial(
            result['motion'], parameters, result['seed'], result['report'],
            result['wall_time_s'], result['host'], result['domain_id'], result['note'])))
    figures = [trial for _, trial in sorted(gathered, key=lambda pair: pair[0])]
    by_point = {point: [] for point in points}
    for trial in figures:
        by_point[trial.point].append(trial)
    ordered = [trial for point in points for trial in sorted(by_point[point],
                                                            key=lambda t: t.seed)]
    summaries = summarize_grid(ordered)
    table = format_grid_table(summaries, title)
    per_node = {}
    for result in results:
        if result['host']:
            per_node[result['host']] = per_node.get(result['host'], 0) + 1
    table += (f'\ncampaign wall time {wall:.0f} s ({len(trials)} trials, {slots} at once); '
              'trials per Ray node: ' + (', '.join(f'{node} {count}' for node, count
                                                    in sorted(per_node.items())) or 'none'))
    print(table)
    with open(os.path.join(out, 'campaign.txt'), 'w') as stream:
        stream.write(table + '\n')
    document = grid_document(ordered, summaries, title=title, kind=kind, perturbed=perturb,
                             grid=args.grid, seeds=seeds, where=where, slots=slots,
                             ray_nodes=nodes, trials_per_node=per_node, wall_time_s=wall,
                             out=out)
    with open(os.path.join(out, 'campaign.json'), 'w') as stream:
        json.dump(document, stream, indent=2, allow_nan=False)
    return 0 if all(trial.success for trial in ordered) else 1


if __name__ == '__main__':
    sys.exit(main())
