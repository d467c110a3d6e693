"""The tables of campaigns: the benchmark table of a robustness campaign from its run folders,
and the grid campaigns' table (scripts/campaign.py) from the trials' summaries.

A campaign folder holds one run folder per trial, ``<motion>_seed<N>/``, each with the
``report.json`` that scripts/evaluate.py (or scripts/dev/closed_loop.py) wrote from the bag, and for
graph runs the ``wall_time.json`` of scripts/run_motion.sh. Per motion the table gives what
issue #7's benchmark asks for: the success rate over the trials, the wall time of a whole run
(plan and execution), the plan's solve time, the real-time factor and, for the record, the
landing error. A trial without a readable report (a run that crashed) counts as a failure
with no figures; it is never dropped.
"""

import json
import math
import os
import re
import statistics
from dataclasses import asdict, dataclass

TRIAL_DIR = re.compile(r'^(?P<motion>[a-z0-9_]+)_seed(?P<seed>\d+)$')


@dataclass(frozen=True)
class TrialFigures:
    """One trial: its outcome and figures (NaN where the run did not produce one)."""

    motion: str
    seed: int
    success: bool
    wall_time_s: float
    plan_solve_time_s: float
    real_time_factor: float
    landing_error_m: float
    note: str = ''


@dataclass(frozen=True)
class MotionSummary:
    """The trials of one motion: counts, then (median, worst) of each figure over the trials
    that have it (worst: the largest time or error, the smallest real-time factor)."""

    motion: str
    trials: int
    successes: int
    wall_time_s: tuple
    plan_solve_time_s: tuple
    real_time_factor: tuple
    landing_error_m: tuple

    @property
    def success_rate(self):
        return self.successes / self.trials if self.trials else math.nan


def finite_or_nan(value):
    """A finite float, or NaN for None, a non-number or a non-finite value."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return math.nan
    return float(value) if math.isfinite(value) else math.nan


def read_json_object(path):
    """The JSON object in path, or None (missing, unreadable, or not an object)."""
    try:
        with open(path, encoding='utf-8') as stream:
            document = json.load(stream)
    except (OSError, ValueError):
        return None
    return document if isinstance(document, dict) else None


def read_trial(run_dir):
    """TrialFigures of one run folder named ``<motion>_seed<N>`` (ValueError for another name)."""
    match = TRIAL_DIR.match(os.path.basename(os.path.normpath(run_dir)))
    if match is None:
        raise ValueError(f'{run_dir!r} is not a trial folder <motion>_seed<N>')
    motion, seed = match['motion'], int(match['seed'])
    report = read_json_object(os.path.join(run_dir, 'report.json'))
    if report is None:
        return TrialFigures(motion, seed, False, math.nan, math.nan, math.nan, math.nan,
                            'no readable report.json')
    closed_loop = report.get('closed_loop')
    if isinstance(closed_loop, dict):
        # One process, no DDS: its wall time and real-time factor are the loop's own (the
        # plan is solved once per motion, before the loop, and not in them).
        wall_time = finite_or_nan(closed_loop.get('wall_s'))
        sim_time = finite_or_nan(closed_loop.get('sim_s'))
        rtf = sim_time / wall_time if wall_time > 0.0 else math.nan
    else:
        wall = read_json_object(os.path.join(run_dir, 'wall_time.json')) or {}
        wall_time = finite_or_nan(wall.get('wall_time_s'))
        rtf = finite_or_nan(report.get('real_time_factor'))
    return TrialFigures(motion, seed, report.get('success') is True, wall_time,
                        finite_or_nan(report.get('plan_solve_time_s')), rtf,
                        finite_or_nan(report.get('landing_position_error_m')))


def read_campaign(folder):
    """TrialFigures of every trial folder in ``folder``, sorted by motion and seed."""
    trials = [read_trial(os.path.join(folder, name)) for name in os.listdir(folder)
              if TRIAL_DIR.match(name) and os.path.isdir(os.path.join(folder, name))]
    return sorted(trials, key=lambda trial: (trial.motion, trial.seed))


def _median_and_worst(values, worst):
    finite = [v for v in values if not math.isnan(v)]
    if not finite:
        return (math.nan, math.nan)
    return (statistics.median(finite), worst(finite))


def summarize(trials):
    """One MotionSummary per motion, in the order the motions first appear."""
    motions = list(dict.fromkeys(trial.motion for trial in trials))
    summaries = []
    for motion in motions:
        mine = [trial for trial in trials if trial.motion == motion]
        summaries.append(MotionSummary(
            motion=motion, trials=len(mine), successes=sum(t.success for t in mine),
            wall_time_s=_median_and_worst([t.wall_time_s for t in mine], max),
            plan_solve_time_s=_median_and_worst([t.plan_solve_time_s for t in mine], max),
            real_time_factor=_median_and_worst([t.real_time_factor for t in mine], min),
            landing_error_m=_median_and_worst([t.landing_error_m for t in mine], max)))
    return summaries


def format_table(summaries, title):
    """The table as text: one line per motion, medians with the worst value in brackets."""
    def pair(values, digits):
        median, worst = values
        if math.isnan(median):
            return 'n/a'
        return f'{median:.{digits}f} ({worst:.{digits}f})'

    header = (f'{"motion":18s} {"success":>9s} {"wall s":>14s} {"plan s":>14s} '
              f'{"RTF":>12s} {"landing m":>14s}')
    lines = [title, 'median (worst) over the trials; worst = longest time, lowest RTF, '
                    'largest error', header]
    for s in summaries:
        lines.append(f'{s.motion:18s} {f"{s.successes}/{s.trials}":>9s} '
                     f'{pair(s.wall_time_s, 1):>14s} {pair(s.plan_solve_time_s, 1):>14s} '
                     f'{pair(s.real_time_factor, 2):>12s} {pair(s.landing_error_m, 3):>14s}')
    return '\n'.join(lines)


def json_ready(value):
    """value with NaN as None, through lists, tuples and dicts (JSON has no NaN)."""
    if isinstance(value, float) and math.isnan(value):
        return None
    if isinstance(value, (list, tuple)):
        return [json_ready(v) for v in value]
    if isinstance(value, dict):
        return {k: json_ready(v) for k, v in value.items()}
    return value


def campaign_document(trials, summaries):
    """A JSON-ready dict of the trials and the per-motion summaries (NaN as None)."""
    return json_ready({'trials': [asdict(t) for t in trials],
                       'motions': [{**asdict(s), 'success_rate': s.success_rate}
                              for s in summaries]})


# ---- grid campaigns (scripts/campaign.py) ------------------------------------------------------
#
# A grid campaign runs each grid point (a motion and values of its parameters) times seeds. Its
# trials may run on other machines (Ray), so the table is made from the trials' summaries (the
# figures of each report.json, gathered by the campaign tool), not from run folders.


@dataclass(frozen=True)
class GridTrial:
    """One trial of a grid campaign: its grid point, seed, outcome and the bag's figures (NaN
    where the run did not produce one)."""

    motion: str
    parameters: tuple            # ((name, value), ...) in the motion's parameter order
    seed: int
    success: bool
    landing_error_m: float = math.nan
    rotation_deg: float = math.nan
    rotation_target_deg: float = math.nan
    max_tilt_rad: float = math.nan
    plan_solve_time_s: float = math.nan
    wall_time_s: float = math.nan
    real_time_factor: float = math.nan
    host: str = ''
    domain_id: int = -1
    note: str = ''

    @property
    def point(self):
        return (self.motion, self.parameters)


@dataclass(frozen=True)
class GridPointSummary:
    """The trials of one grid point: counts, then (median, worst) of each figure over the
    trials that have it; rotation as (median, least, most)."""

    motion: str
    parameters: tuple
    trials: int
    successes: int
    landing_error_m: tuple
    rotation_deg: tuple
    max_tilt_rad: tuple
    plan_solve_time_s: tuple
    wall_time_s: tuple

    @property
    def label(self):
        return grid_point_label(self.motion, self.parameters)


def grid_point_label(motion, parameters):
    """'forward_jump distance=0.2' (the motion alone when it has no parameter set)."""
    values = ' '.join(f'{name}={value:g}' for name, value in parameters)
    return f'{motion} {values}' if values else motion


def trial_name(motion, parameters, seed):
    """A trial's folder name: '<motion>[_<name><value>]..._seed<N>'."""
    values = ''.join(f'_{name}{value:g}' for name, value in parameters)
    return f'{motion}{values}_seed{seed}'


def grid_trial(motion, parameters, seed, report, wall_time_s=math.nan, host='', domain_id=-1,
               note=''):
    """The GridTrial of one trial from its report.json document (None: the run left no
    readable report, a failure without figures)."""
    parameters = tuple((str(name), float(value)) for name, value in parameters)
    if not isinstance(report, dict):
        return GridTrial(motion, parameters, int(seed), False,
                         wall_time_s=finite_or_nan(wall_time_s), host=host,
                         domain_id=domain_id, note=note or 'no readable report.json')
    closed_loop = report.get('closed_loop')
    rtf = finite_or_nan(report.get('real_time_factor'))
    if isinstance(closed_loop, dict):
        wall = finite_or_nan(closed_loop.get('wall_s'))
        rtf = finite_or_nan(closed_loop.get('sim_s')) / wall if wall > 0.0 else math.nan
    failed = report.get('failed_checks')
    if not note and isinstance(failed, list) and failed:
        note = 'failed: ' + ', '.join(str(name) for name in failed)
    return GridTrial(motion, parameters, int(seed), report.get('success') is True,
                     finite_or_nan(report.get('landing_position_error_m')),
                     finite_or_nan(report.get('rotation_achieved_deg')),
                     finite_or_nan(report.get('rotation_target_deg')),
                     finite_or_nan(report.get('max_tilt_after_touchdown_rad')),
                     finite_or_nan(report.get('plan_solve_time_s')),
                     finite_or_nan(wall_time_s), rtf,
                     host, int(domain_id), note)


def summarize_grid(trials):
    """One GridPointSummary per grid point, in the order the points first appear."""
    points = list(dict.fromkeys(trial.point for trial in trials))
    summaries = []
    for motion, parameters in points:
        mine = [t for t in trials if t.point == (motion, parameters)]
        rotations = [t.rotation_deg for t in mine if not math.isnan(t.rotation_deg)]
        rotation = ((statistics.median(rotations), min(rotations), max(rotations))
                    if rotations else (math.nan, math.nan, math.nan))
        summaries.append(GridPointSummary(
            motion, parameters, len(mine), sum(t.success for t in mine),
            _median_and_worst([t.landing_error_m for t in mine], max), rotation,
            _median_and_worst([t.max_tilt_rad for t in mine], max),
            _median_and_worst([t.plan_solve_time_s for t in mine], max),
            _median_and_worst([t.wall_time_s for t in mine], max)))
    return summaries


def format_grid_table(summaries, title):
    """The table as text: one line per grid point, medians with the worst value in brackets
    (rotation: median and range)."""
    def pair(values, digits):
        median, worst = values
        return 'n/a' if math.isnan(median) else f'{median:.{digits}f} ({worst:.{digits}f})'

    def span(values):
        median, low, high = values
        return 'n/a' if math.isnan(median) else f'{median:.0f} [{low:.0f}, {high:.0f}]'

    width = max([len('grid point')] + [len(s.label) for s in summaries])
    header = (f'{"grid point":{width}s} {"success":>9s} {"landing m":>14s} '
              f'{"rotation deg":>18s} {"tilt rad":>12s} {"plan s":>14s} {"wall s":>14s}')
    lines = [title, 'median (worst) over the trials; rotation: median [least, most]', header]
    for s in summaries:
        lines.append(f'{s.label:{width}s} {f"{s.successes}/{s.trials}":>9s} '
                     f'{pair(s.landing_error_m, 3):>14s} {span(s.rotation_deg):>18s} '
                     f'{pair(s.max_tilt_rad, 2):>12s} {pair(s.plan_solve_time_s, 1):>14s} '
                     f'{pair(s.wall_time_s, 1):>14s}')
    total = sum(s.trials for s in summaries)
    lines.append(f'{sum(s.successes for s in summaries)}/{total} trials succeeded over '
                 f'{len(summaries)} grid points')
    return '\n'.join(lines)


def grid_document(trials, summaries, **meta):
    """A JSON-ready dict: meta (the campaign's settings), every trial, every grid point."""
    def point(parameters):
        return {name: value for name, value in parameters}

    return json_ready({
        **meta,
        'trials': [{**asdict(t), 'parameters': point(t.parameters)} for t in trials],
        'grid_points': [{**asdict(s), 'parameters': point(s.parameters), 'label': s.label}
                        for s in summaries]})
