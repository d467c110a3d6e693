"""scripts/results_table.py and humanoid_recording.results: the documentation's results table
from a campaign's report.json files, and the one-line outcome of a run."""
import datetime
import json
import math
import os
import subprocess
import sys

import pytest

from humanoid_recording.evaluation import Evaluation, outcome_line
from humanoid_recording.results import (BEGIN_MARK, END_MARK, caption, format_markdown,
                                        read_runs, replace_block, summarize)

ROOT = os.path.abspath(os.path.join(os.path.dirname(__file__), '..', '..'))
SCRIPT = os.path.join(ROOT, 'scripts', 'results_table.py')


def report(success, error, rotation, tilt, plan, rtf, motion='backflip'):
    return {'success': success, 'motion': motion, 'landing_position_error_m': error,
            'rotation_achieved_deg': rotation, 'max_tilt_after_touchdown_rad': tilt,
            'plan_solve_time_s': plan, 'real_time_factor': rtf}


def make_run(folder, name, document, commit='abc1234'):
    run = folder / name
    run.mkdir(parents=True)
    if document is not None:
        (run / 'report.json').write_text(json.dumps(document))
    if commit:
        (run / 'commit').write_text(commit + '\n')
    return run


@pytest.fixture
def campaign(tmp_path):
    """Three back flip trials (one fell, one crashed without a report) and two spins."""
    folder = tmp_path / 'campaign'
    make_run(folder, 'backflip_seed1', report(True, 0.02, -359.5, 0.30, 12.0, 0.50))
    make_run(folder, 'backflip_seed2', report(False, 0.60, -450.0, 1.20, 12.0, 0.40))
    make_run(folder, 'backflip_seed3', None)
    make_run(folder, 'spin180_seed1', report(True, 0.05, 177.0, 0.10, 6.5, 0.48, 'spin180'))
    make_run(folder, 'spin180_seed2', report(True, 0.07, 176.0, 0.12, 6.5, 0.46, 'spin180'))
    (folder / 'plans').mkdir()                      # not a trial: ignored
    (folder / 'table.txt').write_text('old table')
    return folder


def test_a_campaign_is_read_trial_by_trial_and_a_crashed_trial_is_a_failure(campaign):
    runs = read_runs([str(campaign)])
    assert [(r.motion, r.success) for r in runs] == [
        ('backflip', True), ('backflip', False), ('backflip', False),
        ('spin180', True), ('spin180', True)]
    assert all(r.perturbed and r.kind == 'graph' for r in runs)
    assert runs[2].note == 'no readable report.json' and math.isnan(runs[2].landing_error_m)
    rows = summarize(runs)
    back, spin = rows
    assert (back.trials, back.successes, spin.trials, spin.successes) == (3, 1, 2, 2)
    assert back.landing_error_m == (pytest.approx(0.31), 0.60)
    assert back.rotation_deg == (pytest.approx(-404.75), -450.0, -359.5)
    assert back.max_tilt_rad == (pytest.approx(0.75), 1.20)
    assert back.real_time_factor == (pytest.approx(0.45), 0.40)
    assert spin.plan_solve_time_s == 6.5


def test_the_markdown_table_and_its_caption(campaign):
    runs = read_runs([str(campaign)])
    now = datetime.datetime(2026, 12, 24, 8, 0, tzinfo=datetime.UTC)
    text = format_markdown(summarize(runs), caption(runs, 'fffffff', now))
    lines = text.splitlines()
    assert lines[0].startswith('| motion | trials | successes | landing error m |')
    assert lines[2] == ('| `backflip` | 3 | 1 | 0.310 (0.600) | -405 (-450 to -360) | '
                        '0.75 (1.20) | 12.0 | 0.45 (0.40) |')
    assert lines[3].startswith('| `spin180` | 2 | 2 | 0.060 (0.070) | 176 (176 to 177) |')
    assert '5 perturbed graph trials (2 motions) by `scripts/robustness.sh`' in lines[-1]
    assert 'commit `abc1234`' in lines[-1] and '2026-12-24 08:00 UTC' in lines[-1]


def test_a_single_run_folder_and_a_plan_that_failed(tmp_path):
    run = make_run(tmp_path, 'backflip_20261224_071500',
                   {'success': False, 'motion': '', 'execute_result': {
                       'motion': 'backflip', 'outcome': 'PLAN_FAILED'}}, commit='')
    runs = read_runs([str(run)])
    assert runs[0].motion == 'backflip' and not runs[0].perturbed and not runs[0].success
    text = format_markdown(summarize(runs), caption(runs, 'fffffff'))
    assert '| `backflip` | 1 | 0 | n/a | n/a | n/a | n/a | n/a |' in text
    assert '1 unperturbed graph run (1 motion) by `scripts/run_motion.sh`' in text
    assert "commit `fffffff` (the runs recorded none" in text


def test_a_folder_without_runs_is_refused(tmp_path):
    with pytest.raises(ValueError, match='neither a campaign folder'):
        read_runs([str(tmp_path)])
    with pytest.raises(ValueError, match='no such folder'):
        read_runs([str(tmp_path / 'missing')])


def test_the_marked_block_is_rewritten_and_the_rest_kept():
    text = f'intro\n{BEGIN_MARK}\nold\n{END_MARK}\noutro\n'
    assert replace_block(text, 'new') == f'intro\n{BEGIN_MARK}\nnew\n{END_MARK}\noutro\n'
    with pytest.raises(ValueError, match='block'):
        replace_block('no markers here', 'new')


def test_the_script_prints_the_block_and_rewrites_a_document(campaign, tmp_path):
    document = tmp_path / 'results.md'
    document.write_text(f'# Results\n\n{BEGIN_MARK}\nstale\n{END_MARK}\n\nMore.\n')
    done = subprocess.run([sys.executable, SCRIPT, str(campaign), '--write', str(document)],
                          capture_output=True, text=True, check=False)
    assert done.returncode == 0, done.stderr
    assert done.stdout.startswith(BEGIN_MARK) and '| `backflip` | 3 | 1 |' in done.stdout
    written = document.read_text()
    assert 'stale' not in written and written.endswith('\n\nMore.\n')
    assert done.stdout.strip() in written
    assert (campaign / 'table.txt').read_text() == 'old table'      # reads the folders only
    done = subprocess.run([sys.executable, SCRIPT, str(tmp_path / 'nothing')],
                          capture_output=True, text=True, check=False)
    assert done.returncode == 2 and 'no such folder' in done.stderr


def evaluation(success, motion='backflip'):
    figures = {'motion': motion, 'landing_position_error_m': 0.02 if success else math.nan,
               'max_tilt_after_touchdown_rad': 0.3 if success else math.nan}
    checks = {'took_off_and_landed': success}
    return Evaluation(figures, checks, [])


def test_the_outcome_line_names_a_plan_that_timed_out():
    result = {'motion': 'backflip', 'accepted': True, 'outcome': 'PLAN_FAILED',
              'message': 'planning failed: solve failed: IPOPT status '
                         'Maximum_WallTime_Exceeded after 120.00 s, 3000 iterations'}
    line = outcome_line(evaluation(False, motion=''), result)
    assert line == ('backflip: PLAN_FAILED (planning failed: solve failed: IPOPT status '
                    'Maximum_WallTime_Exceeded after 120.00 s, 3000 iterations)')


def test_the_outcome_line_otherwise():
    assert outcome_line(evaluation(True), {'outcome': 'STOOD'}).startswith(
        'backflip: SUCCESS; landing error 0.020 m')
    fell = outcome_line(evaluation(False), {'outcome': 'FALLEN', 'message': 'torso down'})
    assert fell.startswith('backflip: FAILED (took_off_and_landed)')
    assert fell.endswith('; phase manager: FALLEN (torso down)')
    assert outcome_line(None, {'motion': 'spin180', 'accepted': False,
                               'message': 'no /execute_motion server within 120 s'}) == \
        'spin180: NOT_STARTED (no /execute_motion server within 120 s)'
    assert outcome_line(None, None, 'table_jump') == 'table_jump: NO_BAG'
    assert outcome_line(evaluation(False, motion=''), None, 'frontflip').startswith(
        'frontflip: FAILED (took_off_and_landed)')
