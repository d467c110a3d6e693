"""index.html of a run's report: the numbers of report.json, what is missing, every picture and
the video.
"""

from __future__ import annotations

import html
import math
from pathlib import Path

from humanoid_recording.report.physics import LiftoffMomentum, TouchdownMomentum, signed
from humanoid_recording.report.render import LANDING_STRIP_S
from humanoid_recording.torque_quality import table_html as torque_table_html

CSS = """body{font-family:sans-serif;margin:1.5em;max-width:1700px;color:#222}
h1{margin-bottom:.2em}table{border-collapse:collapse;margin:.5em 0}
td,th{border:1px solid #ccc;padding:2px 8px;font-size:13px;text-align:left}
.ok{background:#dff0d8}.bad{background:#f2dede}.warn{background:#fcf8e3;padding:.5em;
border:1px solid #e0c97f}img{max-width:100%;border:1px solid #ddd;margin:.3em 0}
.num{font-family:monospace}"""


def _fmt(value) -> str:
    if isinstance(value, bool) or value is None:
        return str(value)
    if isinstance(value, float):
        return f'{value:.4g}' if math.isfinite(value) else str(value)
    if isinstance(value, (list, tuple)):
        return '[' + ', '.join(_fmt(v) for v in value) + ']'
    return str(value)


def _numbers_html(numbers: dict) -> str:
    parts = []
    success = numbers.get('success')
    verdict = 'SUCCESS' if success else 'FAILED'
    parts.append(f'<p class="{"ok" if success else "bad"}" style="padding:.4em">'
                 f'<b>{verdict}</b> (scripts/evaluate.py)'
                 + (f': failed {", ".join(map(html.escape, numbers.get("failed_checks", [])))}'
                    if not success and numbers.get('failed_checks') else '') + '</p>')
    checks = numbers.get('checks') or {}
    if checks:
        parts.append('<table><tr><th>check</th><th>result</th></tr>' + ''.join(
            f'<tr class="{"ok" if ok else "bad"}"><td>{html.escape(name)}</td>'
            f'<td>{"pass" if ok else "FAIL"}</td></tr>' for name, ok in checks.items())
            + '</table>')
    rows = []
    for name, value in sorted(numbers.items()):
        if name in ('checks', 'success', 'failed_checks', 'torque_quality_per_joint'):
            continue
        if isinstance(value, dict):
            for sub, subvalue in sorted(value.items()):
                rows.append((f'{name}.{sub}', subvalue))
        else:
            rows.append((name, value))
    parts.append('<table><tr><th>figure</th><th>value</th></tr>' + ''.join(
        f'<tr><td>{html.escape(name)}</td><td class="num">{html.escape(_fmt(value))}</td></tr>'
        for name, value in rows) + '</table>')
    return '\n'.join(parts)


def _liftoff_html(liftoff: LiftoffMomentum | None) -> str:
    if liftoff is None:
        return '<p>no lift-off in the recording (or no plan)</p>'
    rows = [('CoM velocity (m/s)', signed(liftoff.com_velocity, 3),
             signed(liftoff.planned_com_velocity, 3)),
            ('angular momentum about the CoM (kg m&sup2;/s)',
             signed(liftoff.angular_momentum, 2), signed(liftoff.planned_angular_momentum, 2)),
            ('flight (s)', 'no touchdown' if liftoff.flight_duration is None
             else f'{liftoff.flight_duration:.3f}', f'{liftoff.planned_flight_duration:.3f}')]
    cells = ''.join(f'<tr><td>{label}</td><td>{measured}</td><td>{planned}</td></tr>'
                    for label, measured, planned in rows)
    return (f'<p>The state at {liftoff.time:.3f} s against the plan\'s lift-off knot: in '
            'flight both are fixed but for gravity on v_z.</p><table><tr><th></th>'
            f'<th>measured (x y z)</th><th>plan</th></tr>{cells}</table>')


def _touchdown_html(touchdown: TouchdownMomentum | None) -> str:
    if touchdown is None:
        return '<p>no touchdown in the recording (or no plan)</p>'
    rows = [('about the feet L_c (kg m&sup2;/s)', touchdown.measured, touchdown.planned),
            ('feet - CoM (m)', touchdown.feet_offset, touchdown.planned_feet_offset),
            ('capture point from the feet, x y (m)', touchdown.capture_point,
             touchdown.planned_capture_point)]
    cells = ''.join(f'<tr><td>{label}</td><td>{signed(measured, 3)}</td>'
                    f'<td>{signed(planned, 3)}</td></tr>' for label, measured, planned in rows)
    return ('<p>What the impact hands to the landing: L_c = L_G + (r_G - r_c) &times; m v_G '
            f'of the state at {touchdown.time:.3f} s about the feet\'s centre once down, '
            'x y z in the world; the capture point is where the linear inverted pendulum with '
            'that momentum as CoM speed stops: the landing can stop it only inside the feet '
            '(heel to toe about -0.067..+0.067 m).</p>'
            '<table><tr><th></th><th>measured</th><th>plan</th></tr>'
            + cells + '</table>')


def write_index(report, numbers: dict | None, path: Path) -> None:
    """One page with the numbers, the missing topics, every picture and the video.

    report: the run_report.Report being written (its run, files, skipped outputs, notes and
    the lift-off and touchdown momentum); numbers: report.json's content, or None."""
    run = report.run
    plan = run.plan if run is not None else None
    title = f'{plan.motion} ({plan.mode})' if plan is not None else 'run'
    body = [f'<h1>{html.escape(title)}</h1>',
            f'<p>bag: <code>{html.escape(str(run.bag_path))}</code>; sim time '
            f'{run.start_time:.3f} to {run.end_time:.3f} s'
            + (f'; take-off starts {run.takeoff_start:.3f} s' if run.takeoff_start is not None
               else '')
            + (f', lift-off {run.liftoff:.3f} s' if run.liftoff is not None else '')
            + (f', touchdown {run.touchdown:.3f} s' if run.touchdown is not None else '')
            + '</p>']
    if report.missing_topics or report.skipped:
        items = []
        if report.missing_topics:
            items.append('missing topics: ' + ', '.join(
                f'<code>{html.escape(t)}</code>' for t in report.missing_topics))
        items += [f'not made: <b>{html.escape(name)}</b> ({html.escape(why)})'
                  for name, why in sorted(report.skipped.items())]
        body.append('<div class="warn" id="missing"><b>Incomplete bag</b><ul>' + ''.join(
            f'<li>{item}</li>' for item in items) + '</ul></div>')
    if report.notes:
        body.append('<div class="warn" id="notes"><b>Notes on the recording</b><ul>' + ''.join(
            f'<li>{html.escape(note)}</li>' for note in report.notes) + '</ul></div>')
    body.append('<h2>Numbers</h2>')
    body.append(_numbers_html(numbers) if numbers else
                '<p>no report.json (run scripts/evaluate.py DIR for the verdict)</p>')
    if numbers and numbers.get('torque_quality_per_joint'):
        body.append('<h2>Torque quality</h2><p>Per joint, from scripts/evaluate.py: the applied '
                    'torque against the actuator model at the joint speed and bus recorded '
                    'with it, and the landing\'s chatter (torque_quality.py, '
                    'config/evaluation.yaml).</p>' + torque_table_html(numbers))
    sections = (
        ('keyframes.png', 'Take-off to landing', 'Renders of the recorded states, side view '
         '(x to the right), the camera follows the base. Orange: left leg, teal: right leg, '
         'light: arms, blue: torso. Checker squares are 0.25 m.'),
        ('landing.png', 'After touchdown',
         f'The same camera over the {LANDING_STRIP_S:.1f} s after touchdown.'),
        ('torque.png', 'Torque against the actuator limit (Fig. 9)', 'Applied torque '
         '(/actuator_state) and the interval the sim clipped it to: the actuator model at the '
         'joint speed and bus voltage its physics step started with.'),
        ('tracking_joints.png', 'Take-off tracking: leg joints (Fig. 8)',
         'WBIC q_des (where tracked: mode TRACK, kp &gt; 0) against the measured angles.'),
        ('tracking_centroidal.png', 'Take-off tracking: CoM and angular momentum (Fig. 8)',
         'Plan knots against the CoM and centroidal angular momentum computed with Pinocchio '
         'from /robot_state.'),
        ('timeline.png', 'Timeline', 'Phases and causes, bus voltage, battery power, contact '
         'normal forces: measured (touch sensors) against the landing MPC (first step) and '
         'the take-off plan.'),
    )
    body.append('<h2>Lift-off: the momentum the take-off left with</h2>'
                + _liftoff_html(report.liftoff))
    body.append('<h2>Touchdown: angular momentum about the feet</h2>'
                + _touchdown_html(report.touchdown))
    for name, heading, text in sections:
        body.append(f'<h2>{html.escape(heading)}</h2><p>{text}</p>')
        if name in report.files:
            body.append(f'<img src="{name}" alt="{name}">')
        else:
            why = report.skipped.get(name, 'not made')
            body.append(f'<p class="bad">{html.escape(name)}: {html.escape(why)}</p>')
    body.append('<h2>Video (real time)</h2>')
    video = next((report.files[n] for n in ('run.mp4', 'run.gif') if n in report.files), None)
    if video is None:
        body.append(f'<p class="bad">no video: '
                    f'{html.escape(report.skipped.get("run.mp4", "not made"))}</p>')
    elif video.suffix == '.mp4':
        body.append(f'<video src="{video.name}" controls loop muted width="640"></video>'
                    f'<p><a href="{video.name}">{video.name}</a> (bar at the bottom: phases, '
                    'white mark: now)</p>')
    else:
        body.append(f'<img src="{video.name}" alt="video">')
    page = ('<!DOCTYPE html><html><head><meta charset="utf-8"><title>'
            f'{html.escape(title)} report</title><style>{CSS}</style></head><body>'
            + '\n'.join(body) + '</body></html>\n')
    Path(path).write_text(page, encoding='utf-8')
