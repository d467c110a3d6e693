"""The campaign tier: statistical checks over perturbed graph trials, through scripts/campaign.py.
Hours of CPU on a 2-core machine, so never in CI; run with ``scripts/test.sh -m campaign``
(docs/testing.md, docs/campaigns.md). Sizes: CAMPAIGN_SEEDS (default 10) seeds per grid point,
CAMPAIGN_PARALLEL trials at once (default: the tool's, CPUs / 2), CAMPAIGN_ADDRESS a Ray
cluster (default: a local Ray instance)."""
import json
import os
import subprocess

import pytest

ROOT = os.path.abspath(os.path.join(os.path.dirname(__file__), '..', '..'))
CAMPAIGN = os.path.join(ROOT, 'scripts', 'campaign.py')
SEEDS = int(os.environ.get('CAMPAIGN_SEEDS', '10'))
# The motions of test/e2e/test_motions.py, each at its default parameters.
WORKING_MOTIONS = ['vertical_jump', 'forward_jump', 'lateral_jump', 'spin180', 'table_jump',
                   'frontflip', 'backflip', 'platform_backflip']
# Least share of perturbed graph trials that must stand at a motion's default parameters: the
# graph campaigns recorded in the README stood in 18/20 (front flip) to 10/10 of them.
LEAST_SUCCESS_RATE = 0.8


def run_campaign(out, *args, timeout=6 * 3600):
    command = [CAMPAIGN, *args, '--out', str(out)]
    if os.environ.get('CAMPAIGN_PARALLEL'):
        command += ['--parallel', os.environ['CAMPAIGN_PARALLEL']]
    if os.environ.get('CAMPAIGN_ADDRESS'):
        command += ['--address', os.environ['CAMPAIGN_ADDRESS']]
    result = subprocess.run(command, capture_output=True, text=True, timeout=timeout)
    assert result.returncode in (0, 1), result.stdout[-3000:] + result.stderr[-3000:]
    return result, json.loads((out / 'campaign.json').read_text())


def test_two_graph_trials_at_once_each_on_its_own_domain(tmp_path):
    result, document = run_campaign(tmp_path / 'two', 'vertical_jump', '--seeds', '2',
                                    '--parallel', '2')
    trials = document['trials']
    assert len(trials) == 2 and all(t['success'] for t in trials), result.stdout
    assert len({t['domain_id'] for t in trials}) == 2 and min(t['domain_id'] for t in trials) > 0


@pytest.mark.parametrize('motion', WORKING_MOTIONS)
def test_motion_stands_in_perturbed_graph_trials(motion, tmp_path):
    result, document = run_campaign(tmp_path / motion, motion, '--seeds', str(SEEDS))
    (point,) = document['grid_points']
    assert point['trials'] == SEEDS
    assert point['successes'] >= LEAST_SUCCESS_RATE * SEEDS, result.stdout


def test_parameter_grid_of_every_motion_is_planned_and_run(tmp_path):
    """The issue's grid: both ends, the middle (and the default) of every parameter range, the
    flips' flight duration included, times the seeds. Every grid point must plan, and every
    trial must leave a report from its bag; the success counts are the table's, for the record
    (some ends of the ranges are not expected to stand)."""
    result, document = run_campaign(tmp_path / 'grid', *WORKING_MOTIONS, '--grid', 'ends-mid',
                                    '--seeds', str(SEEDS), timeout=24 * 3600)
    print(result.stdout)
    not_run = [t for t in document['trials'] if t['note'].startswith('not run')]
    assert not not_run, not_run
    from humanoid_recording.campaign import trial_name
    crashed = [t for t in document['trials'] if not (
        tmp_path / 'grid' / trial_name(t['motion'], tuple(t['parameters'].items()), t['seed'])
        / 'report.json').exists()]
    assert not crashed, crashed
