"""End to end: two motions in one graph session without a reset (scripts/run_sequence.sh).

The spin leaves the robot facing -x; the forward jump must then start from there, planned in
the robot's frame, and jump along -x. Each motion is judged from the one bag against the plan
it executed. Sized for a 2-core machine: two cached plans, ~10 s of sim time.
"""
import json
import math
import os
import subprocess

import pytest

ROOT = os.path.abspath(os.path.join(os.path.dirname(__file__), '..', '..'))
RUN_SEQUENCE = os.path.join(ROOT, 'scripts', 'run_sequence.sh')

pytestmark = [pytest.mark.e2e, pytest.mark.slow]


def test_a_forward_jump_after_a_spin_jumps_where_the_robot_faces(tmp_path):
    out = tmp_path / 'sequence'
    result = subprocess.run([RUN_SEQUENCE, '--out', str(out), 'spin180', 'forward_jump'],
                            capture_output=True, text=True, timeout=2400)
    assert result.returncode == 0, result.stdout + result.stderr
    spin = json.loads((out / 'report_0_spin180.json').read_text())
    jump = json.loads((out / 'report_1_forward_jump.json').read_text())
    assert spin['success'] and jump['success'], (spin['failed_checks'], jump['failed_checks'])
    assert spin['motions_in_bag'] == 2 and jump['motion_index'] == 1
    # The jump's plan was moved to the turned robot, and it jumped along its own heading.
    heading = jump['plan_heading_rad']
    assert abs(abs(heading) - math.pi) < 0.3, heading
    start, landed = jump['start_position_xy'], jump['landing_position_xy']
    along = (landed[0] - start[0]) * math.cos(heading) + (landed[1] - start[1]) * math.sin(
        heading)
    assert along > 0.3, (start, landed, heading)
    assert landed[0] < start[0] - 0.3
