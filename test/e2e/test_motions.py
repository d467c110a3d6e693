"""End to end: scripts/run_motion.sh runs the whole graph, and scripts/evaluate.py judges the run
from its bag alone. Each working motion stays here so it keeps working.

Sized for CI (2 cores, 90 min): each run plans (AAKD) and simulates a few seconds in lock-step.
"""
import json
import os
import subprocess

import pytest

ROOT = os.path.abspath(os.path.join(os.path.dirname(__file__), '..', '..'))
RUN_MOTION = os.path.join(ROOT, 'scripts', 'run_motion.sh')

pytestmark = [pytest.mark.e2e, pytest.mark.slow]

# Motions that succeed end to end (docs/results.md): each stood in at least 9 of 10 perturbed
# graph trials of its latest campaign. The front flip lands 0.065-0.098 m off its spot where
# 0.1 m is allowed (test_landing_statistics.py counts it over seeds too); the platform back
# flip's plan takes ~60 s of this test's time.
WORKING_MOTIONS = ['vertical_jump', 'forward_jump', 'lateral_jump', 'spin180', 'table_jump',
                   'frontflip', 'backflip', 'platform_backflip']


# A graph run's outcome varies from run to run (the MPC and the phase manager answer in wall
# time, outside the lock-step), so one run is a draw: a motion passes when its first run
# stands, or else when the next RUNS_AFTER_A_FAILURE runs all do. A landing that stands 9 in 10
# passes with probability 0.98, one at 7 in 10 with 0.85, at 5 in 10 with 0.63, a broken one
# never; the extra runs cost CI time only when the first one failed.
RUNS_AFTER_A_FAILURE = 2


def run_motion(motion, out, *extra, timeout=1500):
    return subprocess.run([RUN_MOTION, motion, '--out', str(out), '--no-report', *extra],
                          capture_output=True, text=True, timeout=timeout)


def motion_run_problems(motion, out):
    """What is wrong with one graph run of the motion (empty: it stood), judged from its bag."""
    result = run_motion(motion, out)
    report_path = out / 'report.json'
    if not report_path.exists():
        return [f'no report.json: {result.stdout}{result.stderr}']
    report = json.loads(report_path.read_text())
    problems = []
    if result.returncode != 0 or not report['success']:
        problems.append(f'{result.stdout.strip()} failed checks {report["failed_checks"]}')
    if not (out / 'bag' / 'metadata.yaml').exists():
        problems.append('no bag metadata.yaml')
    if report['touchdown_time_s'] is None:
        problems.append('no touchdown')     # and so no tilt after it in the report
    elif not report['max_tilt_after_touchdown_rad'] < 0.6:
        problems.append(f'tilt {report["max_tilt_after_touchdown_rad"]:.3f} rad >= 0.6')
    if not report['min_bus_voltage_v'] >= 30.0:
        problems.append(f'bus {report["min_bus_voltage_v"]:.1f} V < 30')
    return problems


@pytest.mark.parametrize('motion', WORKING_MOTIONS)
def test_motion_succeeds_through_run_motion(motion, tmp_path):
    first = motion_run_problems(motion, tmp_path / motion)
    if not first:
        return
    again = [motion_run_problems(motion, tmp_path / f'{motion}_again{i}')
             for i in range(RUNS_AFTER_A_FAILURE)]
    assert not any(again), {'first run': first, 'runs after it': again}


def test_evaluation_fails_a_run_without_the_landing_controller(tmp_path):
    # No MPC: in LANDING the WBIC has no force plan and damps after its grace period, so the
    # robot does not stand. The bag must say so.
    result = run_motion('vertical_jump', tmp_path / 'bad', '--without', 'mpc')
    report = json.loads((tmp_path / 'bad' / 'report.json').read_text())
    assert result.returncode == 1, result.stdout + result.stderr
    assert not report['success']
    assert report['failed_checks'], report


def test_no_take_off_on_a_plan_a_consumer_has_not_acknowledged(tmp_path):
    # The phase manager waits for the plan receipt of every node in plan_consumers: with one
    # that does not exist the goal must end PLAN_FAILED, naming it, and the robot stand.
    # The default 2 s wait: at 0.5 s a loaded CI machine had not yet delivered
    # the plan to the real wbic_node either, and the message named both.
    out = tmp_path / 'unacknowledged'
    result = run_motion('vertical_jump', out,
                        '--node-param', 'phase_manager:plan_consumers:=[wbic_node,ghost_node]',
                        '--node-param', 'phase_manager:plan_ack_wait_s:=2.0')
    assert result.returncode == 1, result.stdout + result.stderr
    execution = json.loads((out / 'execute_result.json').read_text())
    assert execution['outcome'] == 'PLAN_FAILED', execution
    assert 'ghost_node' in execution['message'] and 'wbic_node' not in execution['message']
    report = json.loads((out / 'report.json').read_text())
    assert not report['success'] and report['touchdown_time_s'] is None


def test_bad_requests_fail_fast_without_starting_the_graph(tmp_path):
    result = run_motion('moonwalk', tmp_path / 'a', timeout=300)
    assert result.returncode == 2
    assert 'unknown motion' in result.stderr
    result = run_motion('forward_jump', tmp_path / 'b', '--distance', '3.0', timeout=300)
    assert result.returncode == 2
    assert 'outside its range' in result.stderr
    assert not (tmp_path / 'b' / 'bag').exists()
