"""See a run: plots, pictures and a video of a motion run, from its bag alone (no ROS).

:func:`write_report` reads the bag of a run and writes into an output folder:

- ``torque.png``: applied torque (/joint_states effort) of every joint against the interval the
  actuator model allows at the recorded joint speed (/joint_states velocity) and bus voltage
  (/actuator_state), recomputed with the actuator library (the paper's Fig. 9);
- ``tracking_joints.png``: take-off tracking of the leg joints, WBIC command (/joint_command
  q_des) against the measured angles (/joint_states position);
- ``tracking_centroidal.png``: planned (/motion_plan knots) against actual CoM and centroidal
  angular momentum, the actual ones computed with Pinocchio from /robot_state (Fig. 8);
- ``timeline.png``: the phases (/control_phase) with their causes, bus voltage and battery power
  (/actuator_state), landing-MPC contact forces (/mpc_solution, first step) against the forces
  the sim measured (/robot_state foot_normal_force);
- ``keyframes.png`` (take-off to landing) and ``landing.png`` (the second after touchdown):
  strips of MuJoCo off-screen renders of the recorded states, side camera tracking the base
  (Fig. 1/7 style), and ``run.mp4`` (or ``run.gif``) of the whole run at real time;
- ``index.html`` showing all of it with the numbers of ``report.json`` (scripts/evaluate.py).

A bag without some topic gives every plot it can; :attr:`Report.missing_topics` and the page say
which topics were missing and which outputs were skipped. A path that is not a bag raises
:class:`~humanoid_recording.bag_reader.BagError`.

The computed curves (``TorqueCurves``, ``JointTracking``, ``CentroidalTracking``,
``ForceCurves``) are plain numpy arrays on :class:`Report`, for tests and notebooks.

This module puts the report together; each job is a module of humanoid_recording.report:
``run_data`` (the bag), ``physics`` (the figures), ``plots``, ``render`` (pictures and video),
``page`` (index.html); ``planner_table`` is the planner's Table III
(scripts/dev/report_planner_table.py).
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from humanoid_description import graph
from humanoid_recording.report.page import write_index
from humanoid_recording.report.physics import (CentroidalTracking, ForceCurves, JointTracking,
                                               LiftoffMomentum, TorqueCurves, TouchdownMomentum,
                                               centroidal_tracking, force_curves, joint_tracking,
                                               liftoff_momentum, pinocchio_model, state_arrays,
                                               torque_curves, touchdown_momentum)
from humanoid_recording.report.plots import (plot_centroidal, plot_joint_tracking, plot_timeline,
                                             plot_torque)
from humanoid_recording.report.render import (keyframe_times, landing_times, render_states,
                                              save_strip, write_video)
from humanoid_recording.report.run_data import RunData, load_run

# What each output needs.
OUTPUT_NEEDS = {
    'torque.png': (graph.JOINT_STATES, graph.ACTUATOR_STATE),
    'tracking_joints.png': (graph.JOINT_COMMAND, graph.JOINT_STATES),
    'tracking_centroidal.png': (graph.ROBOT_STATE, graph.MOTION_PLAN),
    'timeline.png': (),  # any of its panels; each panel names what it lacks
    'keyframes.png': (graph.ROBOT_STATE,),
    'landing.png': (graph.ROBOT_STATE,),
    'run.mp4': (graph.ROBOT_STATE,),
}


@dataclass
class Report:
    """What :func:`write_report` wrote and computed."""

    out_dir: Path
    files: dict[str, Path] = field(default_factory=dict)
    missing_topics: list[str] = field(default_factory=list)
    skipped: dict[str, str] = field(default_factory=dict)  # output -> why
    notes: list[str] = field(default_factory=list)
    torque: TorqueCurves | None = None
    joints: JointTracking | None = None
    centroidal: CentroidalTracking | None = None
    forces: ForceCurves | None = None
    touchdown: TouchdownMomentum | None = None
    liftoff: LiftoffMomentum | None = None
    keyframe_times: np.ndarray | None = None
    keyframes: list[np.ndarray] = field(default_factory=list)
    run: RunData | None = None

    def missing_line(self) -> str:
        """One line naming the missing topics and what could not be made ('' if none)."""
        if not self.missing_topics and not self.skipped:
            return ''
        parts = [f'missing topics {", ".join(self.missing_topics) or "none"}']
        if self.skipped:
            parts.append('skipped ' + ', '.join(sorted(self.skipped)))
        return 'report: ' + '; '.join(parts)


def write_report(bag_path, out_dir, actuator_model=None, report_json=None,
                 frame_size: tuple[int, int] = (320, 400), video_size: tuple[int, int] = (480, 360),
                 fps: float = 30.0, video: bool = True, keyframe_count: int = 8,
                 motion_index: int | None = None) -> Report:
    """Write every plot, picture and the video a bag allows, and index.html, into out_dir.

    :param report_json: path of the run's report.json (scripts/evaluate.py) to show, if any.
    :param frame_size: (width, height) of one keyframe render.
    :param motion_index: which motion of a sequence's bag (None: the bag's first take-off).
    :raises BagError: when bag_path is not a bag.
    :raises ValueError: when the bag has no motion_index-th take-off.
    """
    run = load_run(bag_path, motion_index)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    report = Report(out, missing_topics=list(run.missing_topics), run=run)
    for topic, error in run.unreadable.items():
        report.notes.append(f'{topic} did not decode: {error}')
    report.notes += run.notes
    if actuator_model is None:
        from humanoid_actuators import load_default_model
        actuator_model = load_default_model()

    def skip_unless(name: str) -> bool:
        lacking = [t for t in OUTPUT_NEEDS[name] if not run.has(t)]
        if lacking:
            report.skipped[name] = 'needs ' + ', '.join(lacking)
        return not lacking

    if skip_unless('torque.png'):
        report.torque = torque_curves(run, actuator_model)
        plot_torque(run, report.torque, out / 'torque.png')
        report.files['torque.png'] = out / 'torque.png'
    if skip_unless('tracking_joints.png'):
        report.joints = joint_tracking(run)
        plot_joint_tracking(run, report.joints, out / 'tracking_joints.png')
        report.files['tracking_joints.png'] = out / 'tracking_joints.png'
    states = state_arrays(run) if run.has(graph.ROBOT_STATE) else None
    pin_model = pinocchio_model() if states is not None else None
    if skip_unless('tracking_centroidal.png'):
        if run.plan.knots:
            report.centroidal = centroidal_tracking(run, states, pin_model)
            plot_centroidal(run, report.centroidal, out / 'tracking_centroidal.png')
            report.files['tracking_centroidal.png'] = out / 'tracking_centroidal.png'
        else:
            report.skipped['tracking_centroidal.png'] = 'the /motion_plan has no knots'
    if states is not None:
        report.touchdown = touchdown_momentum(run, states, pin_model)
        report.liftoff = liftoff_momentum(run, states, pin_model)
    report.forces = force_curves(run, states)
    plot_timeline(run, report.forces, out / 'timeline.png')  # its panels name what they lack
    report.files['timeline.png'] = out / 'timeline.png'
    if states is not None:
        width, height = frame_size
        report.keyframe_times = keyframe_times(run, keyframe_count)
        report.keyframes = render_states(run, states, report.keyframe_times, width, height)
        save_strip(run, report.keyframes, report.keyframe_times, out / 'keyframes.png',
                   'Take-off to landing (side view from -y, camera follows the base)')
        report.files['keyframes.png'] = out / 'keyframes.png'
        times = landing_times(run, keyframe_count)
        save_strip(run, render_states(run, states, times, width, height), times,
                   out / 'landing.png', f'The {times[-1] - times[0]:.1f} s after touchdown')
        report.files['landing.png'] = out / 'landing.png'
        if video:
            written = write_video(run, states, out / 'run.mp4', *video_size, fps=fps)
            report.files[written.name] = written
    else:
        for name in ('keyframes.png', 'landing.png', 'run.mp4'):
            skip_unless(name)
    numbers = _load_json(report_json) if report_json else None
    write_index(report, numbers, out / 'index.html')
    report.files['index.html'] = out / 'index.html'
    return report


def _load_json(path) -> dict | None:
    try:
        with open(path, encoding='utf-8') as stream:
            return json.load(stream)
    except (OSError, ValueError):
        return None
