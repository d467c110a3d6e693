"""The grid campaign's grid (scripts/campaign.py) and table (humanoid_recording.campaign), on
config/motions.yaml and made-up report.json files: no Ray, no graph."""
import json
import math

import pytest

from humanoid_recording.campaign import (format_grid_table, grid_document, grid_trial,
                                         summarize_grid, trial_name)
from script_loader import load_script


@pytest.fixture(scope='module')
def campaign():
    return load_script('campaign')


@pytest.fixture(scope='module')
def library():
    from humanoid_planner.motions import MotionLibrary
    return MotionLibrary.from_yaml()


def test_ends_mid_grid_covers_every_range_and_its_default(campaign, library):
    points = campaign.grid_points(library, library.names(), 'ends-mid')
    by_motion = {}
    for motion, parameters in points:
        by_motion.setdefault(motion, []).append(parameters)
    assert set(by_motion) == set(library.names())
    for motion, grid in by_motion.items():
        for name, spec in library.spec(motion).parameters.items():
            values = sorted(dict(p)[name] for p in grid)
            assert values[0] == spec.minimum and values[-1] == spec.maximum
            assert any(math.isclose(v, 0.5 * (spec.minimum + spec.maximum)) for v in values)
            assert any(math.isclose(v, spec.default) for v in values)
            assert len(values) == len(set(values))
    # The flips' flight duration is one of their parameters, so on the grid.
    for flip in ('backflip', 'frontflip'):
        assert all('flight_duration' in dict(p) for p in by_motion[flip])
    # A flight duration with a range is swept over it (the vertical jump's).
    flights = sorted(dict(p)['flight_duration'] for p in by_motion['vertical_jump'])
    assert flights == pytest.approx([0.2, 0.3, 0.325, 0.45])   # ends, default, middle


def test_default_grid_is_the_plain_run_and_overrides_are_checked(campaign, library):
    assert campaign.grid_points(library, ['backflip', 'spin180'], 'default') == [
        ('backflip', ()), ('spin180', ())]
    points = campaign.grid_points(library, ['forward_jump'], '3')
    assert [dict(p)['distance'] for _, p in points] == pytest.approx([0.2, 0.45, 0.7])
    overrides = campaign.parse_overrides(['forward_jump.distance=0.3,0.5'])
    points = campaign.grid_points(library, ['forward_jump'], 'ends-mid', overrides)
    assert points == [('forward_jump', (('distance', 0.3),)),
                      ('forward_jump', (('distance', 0.5),))]
    with pytest.raises(ValueError, match='outside its range'):
        campaign.grid_points(library, ['forward_jump'], 'default',
                             campaign.parse_overrides(['forward_jump.distance=0.9']))
    with pytest.raises(ValueError, match='no parameter'):
        campaign.grid_points(library, ['backflip'], 'default',
                             campaign.parse_overrides(['backflip.height=0.3']))
    with pytest.raises(ValueError, match='unknown motion'):
        campaign.grid_points(library, ['moonwalk'], 'default')
    with pytest.raises(ValueError, match='MOTION.NAME'):
        campaign.parse_overrides(['distance=0.3'])


def test_trials_start_with_every_grid_points_first_seed(campaign):
    points = [('a', ()), ('b', (('x', 1.0),))]
    assert campaign.trial_plan(points, [1, 2, 3]) == [
        ('a', (), 1), ('b', (('x', 1.0),), 1), ('a', (), 2), ('a', (), 3),
        ('b', (('x', 1.0),), 2), ('b', (('x', 1.0),), 3)]
    assert trial_name('b', (('x', 1.0),), 2) == 'b_x1_seed2'
    assert trial_name('backflip', (), 4) == 'backflip_seed4'
    assert campaign.default_parallel(False, cpus=2) == 1
    assert campaign.default_parallel(True, cpus=2) == 2
    assert campaign.default_parallel(False, cpus=16) == 8


def _report(success, error, rotation, tilt, plan, failed=()):
    return {'success': success, 'landing_position_error_m': error,
            'rotation_achieved_deg': rotation, 'rotation_target_deg': -360.0,
            'max_tilt_after_touchdown_rad': tilt, 'plan_solve_time_s': plan,
            'real_time_factor': 0.5, 'failed_checks': list(failed)}


def test_grid_table_from_report_files(tmp_path):
    """Synthetic report.json files, read back as the campaign tool does: one line per grid
    point with its success count and figures, a crashed trial a failure without figures."""
    rows = [
        ('backflip', (('flight_duration', 0.45),), 1, _report(True, 0.02, -358.0, 0.3, 14.0)),
        ('backflip', (('flight_duration', 0.45),), 2, _report(True, 0.04, -362.0, 0.4, 14.0)),
        ('backflip', (('flight_duration', 0.45),), 3,
         _report(False, 0.30, -300.0, 1.2, 14.0, ['stands'])),
        ('backflip', (('flight_duration', 0.6),), 1, None),     # no report: crashed
        ('spin180', (('rotation', 1.5),), 1, _report(True, 0.01, 85.0, 0.1, 6.0)),
    ]
    trials = []
    for motion, parameters, seed, report in rows:
        folder = tmp_path / trial_name(motion, parameters, seed)
        folder.mkdir()
        if report is not None:
            (folder / 'report.json').write_text(json.dumps(report))
        path = folder / 'report.json'
        document = json.loads(path.read_text()) if path.exists() else None
        trials.append(grid_trial(motion, parameters, seed, document, wall_time_s=60.0 + seed,
                                 host='h', domain_id=seed))
    assert trials[2].note == 'failed: stands'
    assert not trials[3].success and trials[3].note == 'no readable report.json'
    summaries = summarize_grid(trials)
    assert [s.label for s in summaries] == ['backflip flight_duration=0.45',
                                            'backflip flight_duration=0.6',
                                            'spin180 rotation=1.5']
    flip = summaries[0]
    assert (flip.trials, flip.successes) == (3, 2)
    assert flip.landing_error_m == (0.04, 0.30)            # median, largest
    assert flip.rotation_deg == (-358.0, -362.0, -300.0)   # median, least, most
    assert flip.max_tilt_rad == (0.4, 1.2)
    assert flip.plan_solve_time_s == (14.0, 14.0)
    assert (summaries[1].trials, summaries[1].successes) == (1, 0)
    assert math.isnan(summaries[1].landing_error_m[0])
    table = format_grid_table(summaries, 'a title')
    lines = table.splitlines()
    assert lines[0] == 'a title'
    line = next(row for row in lines if row.startswith('backflip flight_duration=0.45'))
    assert '2/3' in line and '0.040 (0.300)' in line and '-358 [-362, -300]' in line
    assert '0.40 (1.20)' in line and '14.0 (14.0)' in line
    assert 'n/a' in next(row for row in lines if row.startswith('backflip flight_duration=0.6'))
    assert lines[-1] == '3/5 trials succeeded over 3 grid points'
    document = grid_document(trials, summaries, grid='ends-mid')
    text = json.dumps(document, allow_nan=False)           # NaN as null: valid JSON
    assert json.loads(text)['grid_points'][0]['parameters'] == {'flight_duration': 0.45}
    assert document['grid'] == 'ends-mid' and len(document['trials']) == 5
    assert document['trials'][3]['landing_error_m'] is None


def test_closed_loop_reports_take_the_loops_real_time_factor():
    report = {**_report(True, 0.02, 0.0, 0.1, 3.0), 'closed_loop': {'wall_s': 8.0,
                                                                   'sim_s': 4.0}}
    trial = grid_trial('vertical_jump', (), 1, report)
    assert trial.real_time_factor == pytest.approx(0.5)
    assert trial.rotation_target_deg == -360.0 and trial.parameters == ()


def test_closed_loop_latencies_become_closed_loop_arguments_and_bad_ones_are_refused(campaign):
    assert campaign.closed_loop_arguments(False, '') is None           # graph trials
    assert campaign.closed_loop_arguments(True, '') == []
    assert campaign.closed_loop_arguments(True, '2,8') == ['--phase-delay', '2',
                                                          '--mpc-delay', '8']
    for bad in ('2', '2,x', '2,8,1', '-1,2', 'nan,2'):
        with pytest.raises(ValueError, match='two whole numbers'):
            campaign.closed_loop_arguments(True, bad)
    with pytest.raises(ValueError, match='--closed-loop'):
        campaign.closed_loop_arguments(False, '2,8')
