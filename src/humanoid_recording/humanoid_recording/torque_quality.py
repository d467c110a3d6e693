"""Torque quality of a run from its recorded torques: the actuator envelope and chatter.

ROS-free (numpy and an actuator model: ``humanoid_actuators.ActuatorModel``); the evaluation and
the run report call it on the arrays of a bag. Settings: config/evaluation.yaml.

* Envelope: the applied torque (``/actuator_state`` tau_applied, the last physics step of each
  tick) against the model's interval ``torque_limits(speed, bus)`` at the joint speed and the
  bus voltage recorded with it. The sim clips every physics step at the speed that step starts
  with, so the sample is inside the interval at that speed by construction; at the speed it
  ends with it may not be: a joint accelerated into its back-EMF limit (an arm whipped towards
  its no-load speed) or struck at impact. A sample or two outside is the 1 ms step's zero-order
  hold; a run of them is a joint driven past what its motor can give at its speed.
* Chatter: per joint, the reversals per second of the tick-to-tick change of the applied torque
  (d_k = tau_k - tau_k-1; d_k d_k-1 < 0) where both changes exceed a share of the joint's peak
  torque. A torque that switches between 0 and its limit tick to tick reverses on every tick
  (250 per second at 500 Hz); a smooth one only at its extrema, with changes near zero there.
"""
from dataclasses import dataclass

import numpy as np

CONFIG_FILE = 'evaluation.yaml'
SECTION = 'torque_quality'
# N m: the applied torque may lie outside the interval by round-off only.
ROUND_OFF_NM = 1e-6


@dataclass(frozen=True)
class TorqueQualitySettings:
    """config/evaluation.yaml ``torque_quality`` (its comments give each number's reason).

    max_ticks_outside_envelope: consecutive samples a joint's applied torque may lie outside
    the model's interval at the recorded speed and bus. reversal_threshold_share: a reversal
    counts when both tick-to-tick changes exceed this share of the joint's peak torque.
    max_reversals_per_s: the bound on any joint's reversals per second in the landing window
    (None: reported, not checked).
    """

    max_ticks_outside_envelope: int
    reversal_threshold_share: float
    max_reversals_per_s: float | None

    def __post_init__(self):
        ticks = self.max_ticks_outside_envelope
        if isinstance(ticks, bool) or not isinstance(ticks, int) or ticks < 0:
            raise ValueError(f'max_ticks_outside_envelope must be an integer >= 0, not {ticks!r}')
        share = self.reversal_threshold_share
        if not (isinstance(share, (int, float)) and 0.0 < share < 1.0):
            raise ValueError(f'reversal_threshold_share must be in (0, 1), not {share!r}')
        bound = self.max_reversals_per_s
        if bound is not None and not (isinstance(bound, (int, float)) and bound >= 0.0
                                      and np.isfinite(bound)):
            raise ValueError(f'max_reversals_per_s must be a number >= 0 or null, not {bound!r}')

    @classmethod
    def from_mapping(cls, mapping):
        """From the ``torque_quality`` mapping; ValueError names a missing or unknown key."""
        if not isinstance(mapping, dict):
            raise ValueError(f'{SECTION} must be a mapping, not {type(mapping).__name__}')
        names = ('max_ticks_outside_envelope', 'reversal_threshold_share',
                 'max_reversals_per_s')
        unknown = sorted(set(mapping) - set(names))
        missing = [name for name in names if name not in mapping]
        if unknown or missing:
            raise ValueError(f'{SECTION}: unknown keys {unknown}, missing keys {missing}')
        return cls(**{name: mapping[name] for name in names})

    @classmethod
    def from_yaml(cls, path=None):
        """From config/evaluation.yaml (or ``path``)."""
        import yaml

        from humanoid_description.parameters import config_path
        path = config_path(CONFIG_FILE) if path is None else path
        with open(path, encoding='utf-8') as stream:
            document = yaml.safe_load(stream)
        if not isinstance(document, dict) or SECTION not in document:
            raise ValueError(f'{path}: no {SECTION} section')
        return cls.from_mapping(document[SECTION])


def envelope_excess(applied, velocity, bus, actuator_model):
    """(N, J) N m by which each applied torque lies outside the model's interval at its sample's
    joint speed (N, J) and bus voltage (N,); 0 inside, NaN where the speed is not finite."""
    applied = np.asarray(applied, dtype=float)
    velocity = np.asarray(velocity, dtype=float)
    bus = np.asarray(bus, dtype=float)
    if applied.shape != velocity.shape or applied.ndim != 2 or bus.shape != applied.shape[:1]:
        raise ValueError(f'applied {applied.shape} and velocity {velocity.shape} must be (N, J) '
                         f'and bus {bus.shape} (N,)')
    low, high = actuator_model.torque_limits(np.nan_to_num(velocity), bus[:, None])
    excess = np.maximum(0.0, np.maximum(applied - high, low - applied))
    excess[~np.isfinite(velocity) | ~np.isfinite(applied)] = np.nan
    return excess


def longest_runs(mask):
    """(J,) the longest run of consecutive True samples in each column of an (N, J) mask."""
    mask = np.asarray(mask, dtype=bool)
    best = np.zeros(mask.shape[1], dtype=int)
    run = np.zeros(mask.shape[1], dtype=int)
    for row in mask:
        run = np.where(row, run + 1, 0)
        best = np.maximum(best, run)
    return best


def reversal_counts(torque, threshold):
    """(J,) reversals of the tick-to-tick change of an (N, J) torque series: samples k where
    d_k d_k-1 < 0 and both |d| exceed ``threshold`` (J,) N m."""
    torque = np.asarray(torque, dtype=float)
    if torque.shape[0] < 3:
        return np.zeros(torque.shape[1], dtype=int)
    change = np.diff(torque, axis=0)
    big = np.abs(change) > np.asarray(threshold, dtype=float)
    reversal = (change[1:] * change[:-1] < 0.0) & big[1:] & big[:-1]
    return reversal.sum(axis=0).astype(int)


@dataclass
class TorqueQuality:
    """Per joint (arrays in the joint order of the inputs), and the verdicts."""

    joint_names: tuple
    ticks_outside_envelope: np.ndarray     # samples outside the interval, whole run
    longest_outside_ticks: np.ndarray      # the longest consecutive run of them
    max_envelope_excess_nm: np.ndarray
    window_s: float                        # the chatter window's recorded length
    reversals: np.ndarray                  # in the window
    reversals_per_s: np.ndarray
    max_step_share: np.ndarray             # largest |tau_k - tau_k-1| / peak in the window
    settings: TorqueQualitySettings

    @property
    def envelope_ok(self):
        return bool(np.all(self.longest_outside_ticks <= self.settings.max_ticks_outside_envelope))

    @property
    def chatter_ok(self):
        """None when the settings set no bound."""
        bound = self.settings.max_reversals_per_s
        return None if bound is None else bool(np.all(self.reversals_per_s <= bound))

    def worst_joint(self, values):
        """The joint of the largest value ('' when every value is 0)."""
        return self.joint_names[int(np.argmax(values))] if np.max(values) > 0 else ''

    def figures(self):
        """The report.json figures: the worst joint's numbers and a per-joint table."""
        per_joint = {
            name: {'ticks_outside_envelope': int(self.ticks_outside_envelope[j]),
                   'longest_outside_ticks': int(self.longest_outside_ticks[j]),
                   'max_envelope_excess_nm': float(self.max_envelope_excess_nm[j]),
                   'reversals_per_s': float(self.reversals_per_s[j]),
                   'max_step_share': float(self.max_step_share[j])}
            for j, name in enumerate(self.joint_names)}
        return {
            'longest_outside_envelope_ticks': int(self.longest_outside_ticks.max()),
            'longest_outside_envelope_joint': self.worst_joint(self.longest_outside_ticks),
            'max_envelope_excess_nm': float(self.max_envelope_excess_nm.max()),
            'max_chatter_reversals_per_s': float(self.reversals_per_s.max()),
            'max_chatter_joint': self.worst_joint(self.reversals_per_s),
            'chatter_window_s': float(self.window_s),
            'torque_quality_per_joint': per_joint,
        }


def torque_quality(time, applied, velocity, bus, actuator_model, window, settings,
                   joint_names=None):
    """TorqueQuality of a recorded run.

    time (N,) s, applied and velocity (N, J) N m and rad/s, bus (N,) V: the samples (sorted by
    time, each speed and bus the ones recorded with its torque). window: (start, end) s of the
    chatter measure (the landing), or None for no chatter figures (zeros).
    """
    time = np.asarray(time, dtype=float)
    applied = np.asarray(applied, dtype=float)
    if time.shape != applied.shape[:1]:
        raise ValueError(f'time {time.shape} does not match applied {applied.shape}')
    names = tuple(joint_names if joint_names is not None else actuator_model.joint_names)
    excess = envelope_excess(applied, velocity, bus, actuator_model)
    outside = np.nan_to_num(excess) > ROUND_OFF_NM
    peak = np.asarray(actuator_model.peak_torque, dtype=float)
    reversals = np.zeros(applied.shape[1], dtype=int)
    step_share = np.zeros(applied.shape[1])
    length = 0.0
    if window is not None:
        inside = (time >= window[0]) & (time <= window[1])
        if inside.sum() >= 2:
            series = applied[inside]
            length = float(time[inside][-1] - time[inside][0])
            reversals = reversal_counts(series, settings.reversal_threshold_share * peak)
            step_share = np.nanmax(np.abs(np.diff(series, axis=0)), axis=0) / peak
    per_s = reversals / length if length > 0.0 else np.zeros(applied.shape[1])
    return TorqueQuality(names, outside.sum(axis=0).astype(int), longest_runs(outside),
                         np.nan_to_num(np.nanmax(np.where(np.isnan(excess), 0.0, excess),
                                                 axis=0)),
                         length, reversals, per_s, step_share, settings)


def matching_samples(time, other_time, tolerance=1e-6):
    """(i, j): the indices of ``time`` and of ``other_time`` whose stamps agree (to
    ``tolerance`` s), in the order of ``time``: the torque sample and the state of one tick."""
    time = np.asarray(time, dtype=float)
    other_time = np.asarray(other_time, dtype=float)
    if not other_time.size:
        return np.zeros(0, dtype=int), np.zeros(0, dtype=int)
    order = np.argsort(other_time, kind='stable')
    sorted_time = other_time[order]
    position = np.clip(np.searchsorted(sorted_time, time), 1, len(sorted_time) - 1)
    position = np.where(np.abs(sorted_time[position - 1] - time)
                        <= np.abs(sorted_time[position] - time), position - 1, position)
    if len(sorted_time) == 1:
        position = np.zeros_like(position)
    keep = np.abs(sorted_time[position] - time) <= tolerance
    return np.flatnonzero(keep), order[position[keep]]


def table_html(figures):
    """The per-joint table of ``TorqueQuality.figures()`` (as in report.json) as HTML; '' if
    the figures have none."""
    import html
    per_joint = figures.get('torque_quality_per_joint') if figures else None
    if not per_joint:
        return ''
    from humanoid_description.joints import JOINT_NAMES
    # report.json sorts its keys: the rows in the joint order again.
    names = [n for n in JOINT_NAMES if n in per_joint] + sorted(set(per_joint) - set(JOINT_NAMES))
    rows = []
    for name in names:
        values = per_joint[name]
        outside = values['longest_outside_ticks']
        rows.append(
            f'<tr><td>{html.escape(name)}</td>'
            f'<td class="num">{values["ticks_outside_envelope"]}</td>'
            f'<td class="num{" bad" if outside else ""}">{outside}</td>'
            f'<td class="num">{values["max_envelope_excess_nm"]:.2f}</td>'
            f'<td class="num">{values["reversals_per_s"]:.1f}</td>'
            f'<td class="num">{100 * values["max_step_share"]:.0f}</td></tr>')
    return ('<table><tr><th>joint</th><th>samples outside the envelope</th>'
            '<th>longest run (ticks)</th><th>most outside (N m)</th>'
            f'<th>chatter: reversals / s over {figures.get("chatter_window_s", 0.0):.1f} s '
            'of landing</th><th>largest tick-to-tick change (% of peak)</th></tr>'
            + ''.join(rows) + '</table>')
