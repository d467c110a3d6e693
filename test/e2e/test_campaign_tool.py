"""The campaign tool (scripts/campaign.py) in its local mode: a small real campaign on a Ray
instance of its own, two trials at once, gathered into one table and one JSON. Closed loop
(scripts/dev/closed_loop.py) to keep it cheap; the graph campaigns are the campaign tier's
(test/campaign) and docs/campaigns.md's."""
import json
import os
import subprocess

ROOT = os.path.abspath(os.path.join(os.path.dirname(__file__), '..', '..'))
CAMPAIGN = os.path.join(ROOT, 'scripts', 'campaign.py')


def test_local_campaign_runs_trials_as_ray_tasks_and_gathers_one_table(tmp_path):
    out = tmp_path / 'campaign'
    result = subprocess.run([CAMPAIGN, 'vertical_jump', '--seeds', '2', '--closed-loop',
                             '--parallel', '2', '--out', str(out)],
                            capture_output=True, text=True, timeout=900)
    assert result.returncode == 0, result.stdout[-3000:] + result.stderr[-3000:]
    document = json.loads((out / 'campaign.json').read_text())
    assert document['slots'] == 2 and document['ray_nodes'] == 1
    assert document['kind'].startswith('closed loop') and document['perturbed']
    trials = document['trials']
    assert [(t['motion'], t['seed']) for t in trials] == [('vertical_jump', 1),
                                                          ('vertical_jump', 2)]
    assert all(t['success'] and t['parameters'] == {} for t in trials), trials
    for trial in trials:
        report = json.loads((out / f'vertical_jump_seed{trial["seed"]}' / 'report.json')
                            .read_text())
        assert report['success'] and report['closed_loop']['outcome'] == 'STAND'
        assert trial['landing_error_m'] == report['landing_position_error_m']
        assert trial['plan_solve_time_s'] == report['plan_solve_time_s']
    (point,) = document['grid_points']
    assert (point['label'], point['trials'], point['successes']) == ('vertical_jump', 2, 2)
    table = (out / 'campaign.txt').read_text()
    assert table in result.stdout
    line = next(row for row in table.splitlines() if row.startswith('vertical_jump '))
    assert '2/2' in line
    assert '2/2 trials succeeded over 1 grid points' in table
