"""The robustness campaign's benchmark table (humanoid_recording.campaign), on made-up folders."""
import json
import math
import os
import subprocess
import sys

import pytest

from humanoid_recording.campaign import (campaign_document, format_table, read_campaign,
                                         read_trial, summarize)

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


def make_trial(folder, name, report=None, wall_time=None, raw_report=None):
    run = folder / name
    run.mkdir()
    if raw_report is not None:
        (run / 'report.json').write_text(raw_report)
    elif report is not None:
        (run / 'report.json').write_text(json.dumps(report))
    if wall_time is not None:
        (run / 'wall_time.json').write_text(json.dumps({'wall_time_s': wall_time}))
    return run


def graph_report(success, plan, rtf, error):
    return {'success': success, 'plan_solve_time_s': plan, 'real_time_factor': rtf,
            'landing_position_error_m': error}


def test_graph_trials_summarised_per_motion(tmp_path):
    make_trial(tmp_path, 'spin180_seed1', graph_report(True, 8.0, 0.20, 0.03), 60.0)
    make_trial(tmp_path, 'spin180_seed2', graph_report(True, 10.0, 0.10, 0.05), 80.0)
    make_trial(tmp_path, 'spin180_seed3', graph_report(False, 9.0, 0.30, 0.40), 70.0)
    make_trial(tmp_path, 'table_jump_seed1', graph_report(True, 20.0, 0.15, 0.01), 90.0)
    (tmp_path / 'spin180_seed1.log').write_text('a log, not a trial')
    (tmp_path / 'plans').mkdir()
    summaries = summarize(read_campaign(str(tmp_path)))
    assert [s.motion for s in summaries] == ['spin180', 'table_jump']
    spin = summaries[0]
    assert (spin.trials, spin.successes) == (3, 2)
    assert spin.success_rate == pytest.approx(2 / 3)
    assert spin.wall_time_s == (70.0, 80.0)          # median, longest
    assert spin.plan_solve_time_s == (9.0, 10.0)
    assert spin.real_time_factor == (0.20, 0.10)     # median, lowest
    assert spin.landing_error_m == (0.05, 0.40)
    table = format_table(summaries, 'title line')
    assert table.splitlines()[0] == 'title line'
    spin_line = next(line for line in table.splitlines() if line.startswith('spin180'))
    assert '2/3' in spin_line and '70.0 (80.0)' in spin_line and '0.20 (0.10)' in spin_line


def test_a_crashed_trial_counts_as_a_failure_without_figures(tmp_path):
    make_trial(tmp_path, 'backflip_seed1', graph_report(True, 30.0, 0.2, 0.05), 100.0)
    make_trial(tmp_path, 'backflip_seed2')                          # no report at all
    make_trial(tmp_path, 'backflip_seed3', raw_report='{truncated')  # unreadable
    trials = read_campaign(str(tmp_path))
    assert [t.seed for t in trials] == [1, 2, 3]
    assert [t.success for t in trials] == [True, False, False]
    assert trials[1].note and math.isnan(trials[1].wall_time_s)
    summary = summarize(trials)[0]
    assert (summary.trials, summary.successes) == (3, 1)
    assert summary.plan_solve_time_s == (30.0, 30.0)   # only the trial that has one
    document = campaign_document(trials, [summary])
    json.dumps(document, allow_nan=False)             # NaN written as null, valid JSON
    assert document['trials'][1]['plan_solve_time_s'] is None


def test_closed_loop_trials_take_the_loops_own_wall_time_and_rtf(tmp_path):
    report = graph_report(True, 5.0, 0.9, 0.02)
    report['closed_loop'] = {'wall_s': 8.0, 'sim_s': 4.0}
    trial = read_trial(str(make_trial(tmp_path, 'frontflip_seed7', report)))
    assert (trial.motion, trial.seed) == ('frontflip', 7)
    assert trial.wall_time_s == 8.0
    assert trial.real_time_factor == pytest.approx(0.5)


def test_bad_figures_become_nan_and_success_must_be_true(tmp_path):
    report = {'success': 'yes', 'plan_solve_time_s': None, 'real_time_factor': 'fast',
              'landing_position_error_m': True}
    trial = read_trial(str(make_trial(tmp_path, 'lateral_jump_seed1', report, wall_time=-1)))
    assert trial.success is False
    assert all(math.isnan(v) for v in (trial.plan_solve_time_s, trial.real_time_factor,
                                        trial.landing_error_m))
    assert 'n/a' in format_table(summarize([trial]), 't')
    with pytest.raises(ValueError, match='not a trial folder'):
        read_trial(str(tmp_path / 'plans'))


def test_script_writes_the_table_and_fails_on_an_empty_folder(tmp_path):
    make_trial(tmp_path, 'vertical_jump_seed1', graph_report(True, 7.0, 0.25, 0.004), 60.0)
    script = os.path.join(ROOT, 'scripts', 'benchmark_table.py')
    done = subprocess.run([sys.executable, script, str(tmp_path)], capture_output=True,
                          text=True, check=False)
    assert done.returncode == 0, done.stderr
    assert 'vertical_jump' in done.stdout and '1/1' in done.stdout
    assert (tmp_path / 'table.txt').read_text().strip() == done.stdout.strip()
    assert json.loads((tmp_path / 'benchmark.json').read_text())['motions'][0]['successes'] == 1
    empty = tmp_path / 'empty'
    empty.mkdir()
    done = subprocess.run([sys.executable, script, str(empty)], capture_output=True,
                          text=True, check=False)
    assert done.returncode == 2 and 'no <motion>_seed<N> trial' in done.stderr
