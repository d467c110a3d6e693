"""Torque quality (humanoid_recording.torque_quality): the actuator envelope at the recorded
speed and the chatter measure, on synthetic torque series that pass and that fail."""
import numpy as np
import pytest

from humanoid_actuators import load_default_model
from humanoid_description.joints import JOINT_NAMES, NUM_JOINTS
from humanoid_recording.torque_quality import (TorqueQualitySettings, envelope_excess,
                                               longest_runs, matching_samples, reversal_counts,
                                               table_html, torque_quality)

DT = 0.002
BUS = 55.0
ELBOW = JOINT_NAMES.index('left_elbow')
SHOULDER = JOINT_NAMES.index('right_shoulder_abad')


@pytest.fixture(scope='module')
def model():
    return load_default_model()


def settings(ticks=2, share=0.1, bound=20.0):
    return TorqueQualitySettings(ticks, share, bound)


def quiet_run(seconds=1.0):
    """(time, applied, velocity, bus): every joint still, 5 N m held."""
    count = int(round(seconds / DT))
    time = DT * np.arange(count)
    return (time, np.full((count, NUM_JOINTS), 5.0), np.zeros((count, NUM_JOINTS)),
            np.full(count, BUS))


def test_the_config_file_loads_and_bad_settings_are_refused():
    loaded = TorqueQualitySettings.from_yaml()
    assert loaded.max_ticks_outside_envelope >= 0
    assert 0.0 < loaded.reversal_threshold_share < 1.0
    for bad in ({'max_ticks_outside_envelope': -1}, {'max_ticks_outside_envelope': 1.5},
                {'reversal_threshold_share': 0.0}, {'reversal_threshold_share': 1.0},
                {'max_reversals_per_s': -1.0}, {'max_reversals_per_s': float('inf')}):
        values = dict(max_ticks_outside_envelope=2, reversal_threshold_share=0.1,
                      max_reversals_per_s=None)
        values.update(bad)
        with pytest.raises(ValueError, match=next(iter(bad))):
            TorqueQualitySettings(**values)
    with pytest.raises(ValueError, match='unknown keys'):
        TorqueQualitySettings.from_mapping({'max_ticks_outside_envelope': 2,
                                            'reversal_threshold_share': 0.1,
                                            'max_reversals_per_s': None, 'extra': 1})
    with pytest.raises(ValueError, match='missing keys'):
        TorqueQualitySettings.from_mapping({'max_ticks_outside_envelope': 2})


def test_envelope_excess_is_the_model_interval_at_each_samples_speed(model):
    rng = np.random.default_rng(3)
    velocity = rng.uniform(-40.0, 40.0, (50, NUM_JOINTS))
    bus = rng.uniform(40.0, 60.0, 50)
    low, high = model.torque_limits(velocity, bus[:, None])
    inside = low + rng.uniform(0.0, 1.0, low.shape) * (high - low)
    assert np.all(envelope_excess(inside, velocity, bus, model) == 0.0)
    above = high + 3.0
    np.testing.assert_allclose(envelope_excess(above, velocity, bus, model), 3.0)
    below = low - 2.0
    np.testing.assert_allclose(envelope_excess(below, velocity, bus, model), 2.0)
    velocity[4, 2] = np.nan
    assert np.isnan(envelope_excess(above, velocity, bus, model)[4, 2])
    with pytest.raises(ValueError, match='must be'):
        envelope_excess(above[:, :3], velocity, bus, model)


def test_longest_runs_and_reversal_counts():
    mask = np.array([[1, 0], [1, 1], [0, 1], [1, 1], [1, 0], [1, 0]], dtype=bool)
    assert longest_runs(mask).tolist() == [3, 3]
    steps = np.array([[0.0], [10.0], [0.0], [10.0], [10.5], [10.0]])
    # Reversals at samples 1 and 2 (changes +10, -10, +10); the 0.5 wiggle is under 1 N m.
    assert reversal_counts(steps, np.array([1.0])).tolist() == [2]
    assert reversal_counts(steps, np.array([20.0])).tolist() == [0]
    assert reversal_counts(steps[:2], np.array([1.0])).tolist() == [0]


def test_a_quiet_run_passes(model):
    time, applied, velocity, bus = quiet_run()
    quality = torque_quality(time, applied, velocity, bus, model, (0.2, 0.8), settings())
    assert quality.envelope_ok and quality.chatter_ok
    assert quality.longest_outside_ticks.max() == 0 and quality.reversals.max() == 0
    assert quality.window_s == pytest.approx(0.6, abs=DT)


def test_an_elbow_driven_past_its_no_load_speed_fails_after_n_ticks(model):
    """An elbow at 34 rad/s (above its no-load speed at 55 V) with 10 N m of motoring torque:
    outside the envelope. Two samples in a row are allowed, three are not."""
    no_load = model.no_load_speed(BUS)[ELBOW]
    assert 34.0 > no_load
    for ticks, ok in ((1, True), (2, True), (3, False), (10, False)):
        time, applied, velocity, bus = quiet_run()
        velocity[200:200 + ticks, ELBOW] = 34.0
        applied[200:200 + ticks, ELBOW] = 10.0
        quality = torque_quality(time, applied, velocity, bus, model, None, settings(ticks=2))
        assert quality.envelope_ok is ok, ticks
        assert quality.longest_outside_ticks[ELBOW] == ticks
        assert quality.ticks_outside_envelope.sum() == ticks
        assert quality.max_envelope_excess_nm[ELBOW] > 10.0
        figures = quality.figures()
        assert figures['longest_outside_envelope_joint'] == 'left_elbow'
        assert figures['torque_quality_per_joint']['left_elbow']['longest_outside_ticks'] == ticks


def test_a_shoulder_switching_between_zero_and_its_limit_chatters(model):
    """0 / 33.6 N m tick to tick for 0.1 s in a 1 s window, from and back to 5 N m: 51
    changes over the threshold, each reversing the one before: 50 reversals per second."""
    peak = model.peak_torque[SHOULDER]
    time, applied, velocity, bus = quiet_run(1.2)
    applied[100:150, SHOULDER] = np.where(np.arange(50) % 2, peak, 0.0)
    quality = torque_quality(time, applied, velocity, bus, model, (0.1, 1.1), settings())
    assert quality.reversals[SHOULDER] == 50
    assert quality.reversals_per_s[SHOULDER] == pytest.approx(50.0, rel=0.01)
    assert quality.chatter_ok is False and quality.envelope_ok
    assert quality.max_step_share[SHOULDER] == pytest.approx(1.0)
    assert quality.figures()['max_chatter_joint'] == 'right_shoulder_abad'
    # Outside the window it is not the landing's.
    late = torque_quality(time, applied, velocity, bus, model, (0.5, 1.1), settings())
    assert late.reversals.max() == 0 and late.chatter_ok
    # Reported but not judged without a bound.
    assert torque_quality(time, applied, velocity, bus, model, (0.1, 1.1),
                          settings(bound=None)).chatter_ok is None


def test_smooth_and_small_torque_changes_are_not_chatter(model):
    """A landing-like torque: a 5 ms rise to 30 N m, a 4 Hz sway of 15 N m and encoder-noise
    ripple of 0.1 N m: no reversal above 10 % of any peak."""
    time, applied, velocity, bus = quiet_run(2.0)
    rng = np.random.default_rng(0)
    rise = np.clip((time - 0.2) / 0.005, 0.0, 1.0) * 30.0
    applied += (rise + 15.0 * np.sin(2 * np.pi * 4.0 * time))[:, None]
    applied += rng.normal(0.0, 0.1, applied.shape)
    applied = np.clip(applied, -33.0, 33.0)
    quality = torque_quality(time, applied, velocity, bus, model, (0.2, 2.0), settings())
    assert quality.reversals.max() == 0 and quality.chatter_ok


def test_matching_samples_pairs_the_ticks_stamps():
    time = np.array([0.0, 0.002, 0.004, 0.006])
    other = np.array([0.006, 0.002, 0.0, 0.5])        # out of order, 0.004 missing
    rows, others = matching_samples(time, other)
    assert rows.tolist() == [0, 1, 3] and others.tolist() == [2, 1, 0]
    assert matching_samples(time, np.array([0.002]))[0].tolist() == [1]
    assert matching_samples(time, np.zeros(0))[0].size == 0


def test_the_html_table_has_a_row_per_joint(model):
    time, applied, velocity, bus = quiet_run()
    figures = torque_quality(time, applied, velocity, bus, model, (0.2, 0.8),
                             settings()).figures()
    page = table_html(figures)
    assert page.count('<tr>') == NUM_JOINTS + 1 and 'left_elbow' in page
    assert table_html({}) == ''
