"""The report's matplotlib figures (Agg, no display): torque against the limit (Fig. 9), take-off
tracking of the joints and the centroidal quantities (Fig. 8), the timeline of phases, battery
and contact forces.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from humanoid_description import graph
from humanoid_description.joints import (CONTACT_NAMES, JOINT_NAMES, LEG_JOINTS, NUM_CONTACTS,
                                         NUM_JOINTS)
from humanoid_recording.report.physics import (CentroidalTracking, ForceCurves, JointTracking,
                                               TorqueCurves)
from humanoid_recording.report.run_data import RunData, nearest_index, stamp_order

LEG_JOINT_INDICES = tuple(i for i, name in enumerate(JOINT_NAMES)
                          if name.split('_', 1)[1] in LEG_JOINTS)
PHASE_COLOURS = {'STAND': '#b0b0b0', 'TAKEOFF': '#4c72b0', 'FLIGHT': '#55a868',
                 'LANDING': '#dd8452', 'FALLEN': '#c44e52', 'DAMPING': '#8172b3'}


def pyplot():
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    return plt


def _shade_phases(ax, run: RunData, window: tuple[float, float], labels: bool = False) -> None:
    """Light background spans of the phases (and dotted lift-off / touchdown lines)."""
    for span in run.phases:
        start, end = max(span.start, window[0]), min(span.end, window[1])
        if end > start and span.name != 'STAND':
            ax.axvspan(start, end, color=PHASE_COLOURS.get(span.name, '#dddddd'), alpha=0.10,
                       lw=0, label=span.name if labels else None)
    for time in (run.liftoff, run.touchdown):
        if time is not None and window[0] <= time <= window[1]:
            ax.axvline(time, color='k', lw=0.6, ls=':')


def _mask(time: np.ndarray, window: tuple[float, float]) -> np.ndarray:
    return (time >= window[0]) & (time <= window[1])


def plot_torque(run: RunData, curves: TorqueCurves, path: Path) -> None:
    """Fig. 9: each joint's applied torque inside the model's interval over the motion."""
    plt = pyplot()
    window = run.motion_window()
    keep = _mask(curves.time, window)
    time = curves.time[keep]
    utilisation = curves.utilisation()[keep]
    excess = curves.excess()[keep]
    # One column per limb (left leg, right leg, left arm, right arm), hip to ankle downwards.
    fig, axes = plt.subplots(5, 4, figsize=(17, 14), sharex=True)
    for ax in axes.ravel():
        ax.set_visible(False)
    for j in range(NUM_JOINTS):
        side, limb_row = divmod(j, len(JOINT_NAMES) // 2)
        leg = limb_row < len(LEG_JOINTS)
        ax = axes[limb_row if leg else limb_row - len(LEG_JOINTS), side + (0 if leg else 2)]
        ax.set_visible(True)
        ax.plot(time, curves.tau_max[keep, j], color='#c44e52', lw=0.9, label='limit')
        ax.plot(time, curves.tau_min[keep, j], color='#c44e52', lw=0.9)
        ax.plot(time, curves.applied[keep, j], color='#4c72b0', lw=0.8, label='applied')
        _shade_phases(ax, run, window)
        worst, over = _nanmax(utilisation[:, j]), _nanmax(excess[:, j])
        title = f'{JOINT_NAMES[j]}  max {100 * worst:.0f} % of limit'
        if over > 1e-6:
            title += f', {over:.2g} N m over'
        ax.set_title(title, fontsize=9, color='#c44e52' if worst >= 0.999 else 'k')
        ax.tick_params(labelsize=7, labelbottom=True)
        ax.grid(alpha=0.3)
        ax.set_ylabel('N m', fontsize=8)
    for ax in list(axes[-1, :2]) + list(axes[2, 2:]):
        ax.set_xlabel('sim time, s', fontsize=8)
    axes[0, 0].legend(fontsize=7, loc='upper right')
    fig.suptitle('Joint torque against the interval the sim clipped it to: the actuator model '
                 'at the step\'s joint speed and bus voltage (dotted: lift-off, touchdown)',
                 fontsize=11)
    fig.subplots_adjust(left=0.045, right=0.99, bottom=0.04, top=0.945, hspace=0.38,
                        wspace=0.22)
    fig.savefig(path, dpi=90)
    plt.close(fig)


def _nanmax(values: np.ndarray) -> float:
    """Largest finite value (NaN when there is none), without numpy's all-NaN warning."""
    finite = values[np.isfinite(values)]
    return float(finite.max()) if finite.size else float('nan')


def _takeoff_window(run: RunData, lead: float = 0.1) -> tuple[float, float]:
    """Take-off start to a little after touchdown (or the plan's end)."""
    start = run.takeoff_start if run.takeoff_start is not None else run.start_time
    end = run.touchdown
    if end is None and run.plan is not None and run.plan_start is not None:
        end = run.plan_start + float(run.plan.touchdown_time)
    if end is None:
        end = run.end_time
    return max(run.start_time, start - lead), min(run.end_time, end + lead)


def plot_joint_tracking(run: RunData, tracking: JointTracking, path: Path) -> None:
    """Fig. 8 (joints): commanded and measured angles of the leg joints during take-off."""
    plt = pyplot()
    window = _takeoff_window(run)
    cmd = _mask(tracking.command_time, window)
    meas = _mask(tracking.time, window)
    fig, axes = plt.subplots(2, 5, figsize=(16, 6), sharex=True)
    for ax, j in zip(axes.ravel(), LEG_JOINT_INDICES):
        ax.plot(tracking.command_time[cmd], np.degrees(tracking.q_des[cmd, j]), color='#dd8452',
                lw=1.2, ls='--', label='commanded (WBIC q_des)')
        ax.plot(tracking.time[meas], np.degrees(tracking.q[meas, j]), color='#4c72b0', lw=1.0,
                label='measured')
        _shade_phases(ax, run, window)
        error = _tracking_error(tracking, j, window)
        ax.set_title(f'{JOINT_NAMES[j]}  rms err {error:.1f} deg', fontsize=9)
        _at_least(ax, 5.0)
        ax.tick_params(labelsize=7)
        ax.grid(alpha=0.3)
    for ax in axes[:, 0]:
        ax.set_ylabel('deg', fontsize=8)
    for ax in axes[-1]:
        ax.set_xlabel('sim time, s', fontsize=8)
    axes[0, 0].legend(fontsize=7)
    fig.suptitle('Take-off tracking of the leg joints (shaded: TAKEOFF, FLIGHT, LANDING; '
                 'dotted: lift-off, touchdown)', fontsize=11)
    fig.subplots_adjust(left=0.045, right=0.99, bottom=0.09, top=0.89, hspace=0.3,
                        wspace=0.22)
    fig.savefig(path, dpi=90)
    plt.close(fig)


def _tracking_error(tracking: JointTracking, joint: int, window: tuple[float, float]) -> float:
    """RMS of commanded minus measured angle (deg), measured taken at the command stamps."""
    keep = _mask(tracking.command_time, window) & np.isfinite(tracking.q_des[:, joint])
    if not keep.any() or tracking.time.size == 0:
        return float('nan')
    measured = tracking.q[nearest_index(tracking.time, tracking.command_time[keep]), joint]
    error = tracking.q_des[keep, joint] - measured
    error = error[np.isfinite(error)]
    return float(np.degrees(np.sqrt(np.mean(error ** 2)))) if error.size else float('nan')


def plot_centroidal(run: RunData, tracking: CentroidalTracking, path: Path) -> None:
    """Fig. 8 (centroidal): planned against actual CoM and angular momentum about the CoM."""
    plt = pyplot()
    window = _takeoff_window(run, lead=0.1)
    if tracking.plan_time.size:
        window = (max(run.start_time, min(window[0], tracking.plan_time[0] - 0.1)),
                  min(run.end_time, max(window[1], tracking.plan_time[-1] + 0.1)))
    keep = _mask(tracking.time, window)
    fig, axes = plt.subplots(2, 3, figsize=(15, 7), sharex=True)
    rows = ((tracking.com, tracking.plan_com, 'CoM', 'm', 0.05),
            (tracking.angular_momentum, tracking.plan_angular_momentum,
             'centroidal angular momentum', 'kg m$^2$/s', 0.2))
    for r, (actual, planned, name, unit, min_span) in enumerate(rows):
        for a, axis in enumerate('xyz'):
            ax = axes[r, a]
            ax.plot(tracking.plan_time, planned[:, a], 'o--', color='#dd8452', ms=3, lw=1.2,
                    label='planned (/motion_plan)')
            ax.plot(tracking.time[keep], actual[keep, a], color='#4c72b0', lw=1.0,
                    label='actual (Pinocchio, /robot_state)')
            _shade_phases(ax, run, window)
            ax.set_title(f'{name} {axis}', fontsize=10)
            _at_least(ax, min_span)
            ax.set_ylabel(unit, fontsize=8)
            ax.tick_params(labelsize=7)
            ax.grid(alpha=0.3)
    for ax in axes[-1]:
        ax.set_xlabel('sim time, s', fontsize=8)
    axes[0, 0].legend(fontsize=7)
    fig.suptitle('Take-off tracking: CoM and centroidal angular momentum (world frame)',
                 fontsize=11)
    fig.subplots_adjust(left=0.06, right=0.99, bottom=0.08, top=0.9, hspace=0.25,
                        wspace=0.25)
    fig.savefig(path, dpi=90)
    plt.close(fig)


def _at_least(ax, span: float) -> None:
    """Widen the y range to at least ``span`` (noise is not magnified into a curve)."""
    low, high = ax.get_ylim()
    if high - low < span:
        middle = 0.5 * (low + high)
        ax.set_ylim(middle - span / 2, middle + span / 2)


def plot_timeline(run: RunData, forces: ForceCurves, path: Path) -> list[str]:
    """Phases, bus voltage, battery power and contact forces on one time axis.

    Returns the notes of panels that had no data (e.g. 'no /mpc_solution').
    """
    plt = pyplot()
    window = run.motion_window()
    notes = []
    fig, axes = plt.subplots(3 + NUM_CONTACTS, 1, figsize=(13, 15), sharex=True,
                             gridspec_kw={'height_ratios': [0.8, 1, 1] + [1] * NUM_CONTACTS})
    ax = axes[0]
    if run.phases:
        for span in run.phases:
            start, end = max(span.start, window[0]), min(span.end, window[1])
            if end < start:
                continue
            ax.barh(0, max(end - start, 1e-3), left=start, height=0.6,
                    color=PHASE_COLOURS.get(span.name, '#dddddd'))
        # Labels of phases that start close together go on the next of three rows.
        width = max(window[1] - window[0], 1e-9)
        previous, row = -np.inf, 0
        for span in (s for s in run.phases if s.end >= window[0]):
            left = max(span.start, window[0])
            row = 0 if (left - previous) / width > 0.2 else (row + 1) % 3
            previous = left
            ax.text(left + 0.002 * width, 0.42 + 0.3 * row, f'{span.name} @ {span.start:.3f} s',
                    fontsize=8, va='bottom')
            ax.text(left + 0.002 * width, -0.42 - 0.3 * row, span.cause, fontsize=7, va='top',
                    clip_on=True, color='#333333')
        ax.set_ylim(-1.5, 1.4)
    else:
        notes.append('no /control_phase: no phases')
        _no_data(ax, 'no /control_phase in the bag')
    ax.set_yticks([])
    ax.set_title('Timeline. Phases (/control_phase: name @ start, cause below)', fontsize=10)
    if run.has(graph.ACTUATOR_STATE):
        actuator = run.series[graph.ACTUATOR_STATE]
        order = stamp_order(actuator)
        time = actuator.publish_time_s[order]
        keep = _mask(time, window)
        bus = np.asarray(actuator.field('bus_voltage'), dtype=float)[order]
        power = np.asarray(actuator.field('battery_power'), dtype=float)[order]
        axes[1].plot(time[keep], bus[keep], color='#4c72b0', lw=1.0)
        axes[1].axhline(30.0, color='#c44e52', lw=0.8, ls='--', label='50 % floor (30 V)')
        axes[1].legend(fontsize=7)
        axes[2].plot(time[keep], power[keep], color='#dd8452', lw=1.0)
    else:
        notes.append('no /actuator_state: no bus voltage, battery power')
        _no_data(axes[1], 'no /actuator_state in the bag')
        _no_data(axes[2], 'no /actuator_state in the bag')
    axes[1].set_ylabel('bus voltage, V', fontsize=8)
    axes[2].set_ylabel('battery power, W', fontsize=8)
    if not forces.mpc_time.size:
        notes.append('no /mpc_solution: no MPC forces')
    if not forces.time.size:
        notes.append('no /robot_state: no measured contact forces')
    for c in range(NUM_CONTACTS):
        ax = axes[3 + c]
        keep = _mask(forces.time, window)
        if forces.time.size:
            ax.plot(forces.time[keep], forces.measured[keep, c], color='#4c72b0', lw=0.9,
                    label='measured normal (touch sensor)')
        if forces.plan_time.size:
            plan_keep = _mask(forces.plan_time, window)
            ax.plot(forces.plan_time[plan_keep], forces.plan_force[plan_keep, c, 2], '--',
                    color='#999999', lw=1.0, label='planned f$_z$ (take-off knots)')
        if forces.mpc_time.size:
            mpc_keep = _mask(forces.mpc_time, window)
            ax.step(forces.mpc_time[mpc_keep], forces.mpc_force[mpc_keep, c, 2], where='post',
                    color='#dd8452', lw=1.2, label='MPC f$_z$ (first step)')
            ok = mpc_keep & forces.mpc_ok
            ax.plot(forces.mpc_time[ok], forces.mpc_force[ok, c, 2], 'o', color='#dd8452',
                    ms=3)
            bad = mpc_keep & ~forces.mpc_ok
            if bad.any():
                ax.plot(forces.mpc_time[bad], forces.mpc_force[bad, c, 2], 'x', color='#c44e52',
                        ms=5, label='MPC failed / fallback')
        if not forces.time.size and not forces.mpc_time.size:
            _no_data(ax, 'no /robot_state and no /mpc_solution in the bag')
        ax.set_ylabel(f'{CONTACT_NAMES[c]}, N', fontsize=8)
    if axes[3].get_legend_handles_labels()[0]:
        axes[3].legend(fontsize=7, loc='upper right')
    for ax in axes[1:]:
        _shade_phases(ax, run, window)
        ax.grid(alpha=0.3)
        ax.tick_params(labelsize=7)
    axes[-1].set_xlabel('sim time, s', fontsize=8)
    axes[0].set_xlim(*window)
    fig.subplots_adjust(left=0.07, right=0.99, bottom=0.035, top=0.975, hspace=0.2)
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return notes


def _no_data(ax, text: str) -> None:
    ax.text(0.5, 0.5, text, transform=ax.transAxes, ha='center', va='center', fontsize=10,
            color='#c44e52')
