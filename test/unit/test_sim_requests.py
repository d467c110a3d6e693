"""Reset and push requests of the simulator library: checked before anything is done."""
import numpy as np
import pytest

pytest.importorskip('mujoco')
from humanoid_actuators import load_default_battery, load_default_model  # noqa: E402
from humanoid_sim.simulator import (MAX_PUSH_SPEED_CHANGE, MAX_START_DROP,  # noqa: E402
                                    HumanoidSimulator)


@pytest.fixture(scope='module')
def sim():
    return HumanoidSimulator(load_default_model(), load_default_battery())


def snapshot(sim):
    return (sim.time, sim.tick, sim.data.qpos.copy(), sim.data.qvel.copy())


def advanced(sim, ticks=25):
    sim.reset('stand')
    for _ in range(ticks):
        sim.step_tick()
    return snapshot(sim)


def same(a, b):
    return a[0] == b[0] and a[1] == b[1] and np.array_equal(a[2], b[2]) and \
        np.array_equal(a[3], b[3])


@pytest.mark.parametrize('position, fragment', [
    ([0.0, 0.0], '3 finite numbers'), ([0.0, 0.0, 0.6, 1.0], '3 finite numbers'),
    ([0.0, float('nan'), 0.6], '3 finite numbers'), ([0.0, 0.0, float('inf')], '3 finite'),
    ([0.0, 0.0, -1.0], 'under the start surface'), ([0.0, 0.0, 0.3], 'under the start'),
    ([0.0, 0.0, 5.0], 'above the start surface'), ([50.0, 0.0, 0.62], 'from the origin')])
def test_a_bad_reset_is_refused_and_changes_nothing(sim, position, fragment):
    before = advanced(sim)
    with pytest.raises(ValueError, match=fragment):
        sim.reset('stand', position)
    assert same(before, snapshot(sim))


def test_the_limits_of_a_reset_are_in_its_message_and_inside_them_it_works(sim):
    with pytest.raises(ValueError, match=r'at least at z 0\.60'):
        sim.reset('stand', [0.0, 0.0, -1.0])
    with pytest.raises(ValueError, match='unknown pose'):
        sim.reset('lying', None)
    standing = sim.start_position('stand')
    sim.reset('stand', standing + [0.1, -0.1, MAX_START_DROP - 0.01])
    assert sim.time == 0.0 and sim.base_position[2] > standing[2] + 0.9
    # The start surface of another scene (the platform's box is 0.4 m high by default).
    with pytest.raises(ValueError, match='under the start surface'):
        sim.start_position('stand', standing, scene='platform', scene_height=None)
    assert sim.start_position('stand', standing + [0, 0, 0.4], scene='platform')[2] > 0.9


@pytest.mark.parametrize('impulse, duration, fragment', [
    ([1.0e6, 0.0, 0.0], 0.01, 'limit'), ([0.0, 0.0, 200.0], 0.01, 'limit'),
    ([float('nan'), 0.0, 0.0], 0.01, 'finite'), ([1.0, 0.0], 0.01, '3 finite'),
    ([1.0, 0.0, 0.0], 0.0, 'duration'), ([1.0, 0.0, 0.0], float('nan'), 'duration'),
    ([1.0, 0.0, 0.0], 2.0, 'duration')])
def test_a_bad_push_is_refused_and_changes_nothing(sim, impulse, duration, fragment):
    before = advanced(sim)
    with pytest.raises(ValueError, match=fragment):
        sim.apply_push('base', impulse, duration)
    assert same(before, snapshot(sim))
    sim.step_tick()
    pushed = snapshot(sim)
    advanced(sim)
    sim.step_tick()
    assert same(pushed, snapshot(sim))     # the refused push left no force behind


def test_the_push_limit_is_the_speed_it_gives(sim):
    sim.reset('stand')
    with pytest.raises(ValueError, match=r'at most (\d+\.?\d*) N s') as refused:
        sim.apply_push('base', [1.0e6, 0.0, 0.0], 0.01)
    largest = float(str(refused.value).split('at most ')[1].split(' N s')[0])
    # ~75 N s on the base in x: its free-floating effective mass is ~15 kg.
    assert 30.0 < largest < 200.0
    sim.apply_push('base', [0.98 * largest, 0.0, 0.0], 0.01)     # inside the limit: taken
    v0 = sim.base_linear_velocity_world
    for _ in range(5):
        sim.step_tick()
    # The ground only takes speed away from the free-floating estimate.
    assert np.linalg.norm(sim.base_linear_velocity_world - v0) < MAX_PUSH_SPEED_CHANGE
    assert np.linalg.norm(sim.base_linear_velocity_world - v0) > 0.5 * MAX_PUSH_SPEED_CHANGE
    sim.reset('stand')
    sim.apply_push('base', [0.0, 5.0, 0.0], 0.01)    # the tests' and robustness push


@pytest.mark.parametrize('height', [0.2, 0.4, 0.5])
def test_a_reset_on_a_platform_stands_on_its_top_at_any_height(height):
    """The start pose stands on the box of the scene's own height (it once stood at the
    default 0.4 m whatever the height: 10 cm inside a 0.5 m box, 20 cm over a 0.2 m one)."""
    platform = HumanoidSimulator(load_default_model(), load_default_battery(), 'platform',
                                 height)
    platform.reset('stand')
    assert platform.non_foot_contacts() == []
    lowest = platform.start_position('stand')[2] - platform.start_position(
        'stand', scene='flat')[2]
    assert lowest == pytest.approx(height, abs=1e-9)
