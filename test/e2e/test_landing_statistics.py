"""The flips' landings as statistics: at each named grid point, N perturbed trials (seeds 1..N)
and at least K must stand, judged from their bags by scripts/evaluate.py's checks.

A landing is a probability, not a property of one seed: single-seed regressions moved with every
tuning (a seed that stood could fall after an unrelated change, and one that fell says nothing
of the rest). Trials run in closed loop (scripts/dev/closed_loop.py: the graph's libraries,
messages and execution order in one process, deterministic for a seed) through the campaign
tool, two at a time as Ray tasks, at the latencies a loaded graph shows (a phase switch 2 ticks
and an MPC solution 8 ticks after the state that caused them, measured from graph bags), the
harder of the graph's latency pairs. The perturbations are config/sim.yaml's perturbed_trial
(masses, friction, joint noise, contact jitter). The graph campaigns at 10 seeds per point are
the campaign tier's (test/campaign).

K of N: each trial is deterministic for its seed, so the test is too; what it says of a code
version is statistical. A version whose landings stand 9 times in 10 (the aim) passes 5 of 6
with probability 0.89, one at 7 in 10 with 0.42, at 5 in 10 with 0.11: a real drop in a
landing's success rate most likely fails it.
"""
import json
import os
import subprocess

import pytest

ROOT = os.path.abspath(os.path.join(os.path.dirname(__file__), '..', '..'))
CAMPAIGN = os.path.join(ROOT, 'scripts', 'campaign.py')

pytestmark = [pytest.mark.slow]

FLIPS = ('backflip', 'frontflip', 'platform_backflip')   # each at its default request
SEEDS = 6                 # N: trials per grid point, seeds 1..N
MIN_STOOD = 5             # K
LATENCY = '2,8'           # ticks: a phase switch, an MPC solution (a loaded graph's)


@pytest.fixture(scope='module')
def flip_campaign(tmp_path_factory, plan_cache_dir):
    out = tmp_path_factory.mktemp('landing_statistics') / 'campaign'
    result = subprocess.run([CAMPAIGN, *FLIPS, '--seeds', str(SEEDS), '--closed-loop',
                             '--latency', LATENCY, '--parallel', '2', '--out', str(out)],
                            capture_output=True, text=True, timeout=1800)
    document_path = out / 'campaign.json'
    assert document_path.exists(), result.stdout[-3000:] + result.stderr[-3000:]
    return json.loads(document_path.read_text()), result


@pytest.mark.parametrize('motion', FLIPS)
def test_a_flip_stands_in_k_of_n_perturbed_trials(flip_campaign, motion):
    document, result = flip_campaign
    assert document['perturbed'] and 'latencies 2,8' in document['kind']
    trials = [t for t in document['trials'] if t['motion'] == motion]
    assert sorted(t['seed'] for t in trials) == list(range(1, SEEDS + 1))
    stood = [t for t in trials if t['success']]
    table = (result.stdout[-3000:] or result.stderr[-3000:])
    assert len(stood) >= MIN_STOOD, (
        f'{motion}: {len(stood)} of {SEEDS} stood (need {MIN_STOOD}); failed seeds '
        f'{[t["seed"] for t in trials if not t["success"]]}\n{table}')
    target = trials[0]['rotation_target_deg']
    for trial in stood:
        assert abs(trial['rotation_deg'] - target) < 15.0, trial
        assert trial['max_tilt_rad'] < 0.6, trial
