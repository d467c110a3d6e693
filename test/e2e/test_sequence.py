"""End to end: three motions in one graph session without a reset (scripts/run_sequence.sh).

The spin leaves the robot facing -x, its feet off the stand pose's stance; the forward jump
must then start from there, planned from the measured stance in the robot's frame, and jump
along -x; the back flip after it, from where that jump left the feet (a back flip from a
landing's stance moved rigidly fell: -406 deg). Each motion is judged from the one bag against
the plan it executed. Sized for a 2-core machine: one cached plan, two from measured stances,
~15 s of sim time.
"""
import json
import math
import os
import subprocess

import pytest

ROOT = os.path.abspath(os.path.join(os.path.dirname(__file__), '..', '..'))
RUN_SEQUENCE = os.path.join(ROOT, 'scripts', 'run_sequence.sh')

pytestmark = [pytest.mark.e2e, pytest.mark.slow]


def test_a_jump_and_a_flip_after_a_spin_start_from_where_the_robot_stands(tmp_path):
    out = tmp_path / 'sequence'
    result = subprocess.run([RUN_SEQUENCE, '--out', str(out), 'spin180', 'forward_jump',
                             'backflip'], capture_output=True, text=True, timeout=2400)
    assert result.returncode == 0, result.stdout + result.stderr
    spin = json.loads((out / 'report_0_spin180.json').read_text())
    jump = json.loads((out / 'report_1_forward_jump.json').read_text())
    flip = json.loads((out / 'report_2_backflip.json').read_text())
    assert spin['success'] and jump['success'] and flip['success'], (
        spin['failed_checks'], jump['failed_checks'], flip['failed_checks'])
    assert spin['motions_in_bag'] == 3 and jump['motion_index'] == 1
    # A landing leaves the feet 0.018-0.26 m off a stand-pose plan's stance (> the 0.01 m of
    # replan_stance_offset_m): a plan was made from the measured stance (the phase manager's
    # log says so).
    log = (out / 'logs' / 'phase_manager.log').read_text()
    assert 'planning from where the robot stands' in log
    # The jump's plan was moved to the turned robot, and it jumped along its own heading.
    heading = jump['plan_heading_rad']
    assert abs(abs(heading) - math.pi) < 0.3, heading
    start, landed = jump['start_position_xy'], jump['landing_position_xy']
    along = (landed[0] - start[0]) * math.cos(heading) + (landed[1] - start[1]) * math.sin(
        heading)
    assert along > 0.3, (start, landed, heading)
    assert landed[0] < start[0] - 0.3
