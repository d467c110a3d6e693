"""End to end at fixed latencies: scripts/dev/closed_loop.py runs the planner, the sim, the phase
machine, the WBIC and the landing MPC (the graph's libraries and messages, in one process) with
the graph's latencies made fixed (a phase switch PHASE_DELAY ticks, an MPC solution MPC_DELAY
ticks after the state that caused it), and the bag is judged by the checks of
scripts/evaluate.py.

Why the front flip is here (it is in test_motions.py too): in the graph those latencies vary
from run to run with the machine's load, and the front flip's landing was marginal at some of
them: an earlier version fell back off its heels (270 deg) in 1 of ~14 graph runs, one of them a
CI run; closed loop it fell the same way on perturbation seed 3 at a phase delay of 2 ticks and
an MPC delay of 8 (the graph's, measured from its bags: 1-2 and 5-9). That case is kept here as
a regression test, with the default latencies unperturbed. These runs are deterministic: a
change that breaks them fails every time, not one time in ten.

The flat back flip is here as a regression test of its landings, not as a claim that it always
lands (32 of 37 closed-loop runs: seeds 0-25 at 1 / 2, 0-10 at 2 / 8). Kept: seed 0
unperturbed at the default latencies, and seed 3 at 2 / 8 (ground friction 0.63), which
clipped 2 % of its take-off, left 2 cm behind the plan and went on over (-424 deg) when planned
at mu 0.5 and stands at the 0.4 of config/motions.yaml.

The platform back flip (off 0.4 m; in the graph test of test_motions.py too): kept, seed 2 at
the graph's 2 / 8, which stood at both delay pairs with the landing 0.014 / 0.017 m off.
"""
import json
import os
import subprocess
import sys

import pytest

ROOT = os.path.abspath(os.path.join(os.path.dirname(__file__), '..', '..'))
CLOSED_LOOP = os.path.join(ROOT, 'scripts', 'dev', 'closed_loop.py')

pytestmark = [pytest.mark.slow]


@pytest.mark.parametrize('motion, rotation_deg, seed, phase_delay, mpc_delay', [
    ('frontflip', 360.0, 0, 1, 2), ('frontflip', 360.0, 3, 2, 8),
    ('backflip', -360.0, 0, 1, 2), ('backflip', -360.0, 3, 2, 8),
    ('platform_backflip', -360.0, 2, 2, 8)])
def test_flip_lands_in_closed_loop(motion, rotation_deg, seed, phase_delay, mpc_delay,
                                   tmp_path_factory, plan_cache_dir):
    out = tmp_path_factory.mktemp(motion) / 'run'
    # The run's one plan cache (test/conftest.py): the plan the planner's tests checked.
    command = [sys.executable, CLOSED_LOOP, motion, '--out', str(out),
               '--phase-delay', str(phase_delay), '--mpc-delay', str(mpc_delay),
               '--plan-cache', plan_cache_dir]
    if seed:
        command += ['--perturb', '--seed', str(seed)]
    result = subprocess.run(command, capture_output=True, text=True, timeout=900)
    report_path = out / 'report.json'
    assert report_path.exists(), result.stdout + result.stderr
    report = json.loads(report_path.read_text())
    assert result.returncode == 0, (result.stdout[-2000:], report['failed_checks'])
    assert report['success'] and report['closed_loop']['outcome'] == 'STAND'
    assert abs(report['rotation_achieved_deg'] - rotation_deg) < 15.0
    assert report['max_tilt_after_touchdown_rad'] < 0.6
