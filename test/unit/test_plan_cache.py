"""humanoid_planner.plan_cache: plans kept on disk between planner processes."""
import os

from humanoid_planner.plan_cache import PlanCache, source_fingerprint


def test_store_and_load_round_trip(tmp_path):
    cache = PlanCache(str(tmp_path / 'plans'), fingerprint='code-a')
    key = cache.key('task', 'aakd', 'settings')
    assert cache.load(key) is None                      # nothing stored yet: a miss
    plan = {'joint_position': [[0.1, 0.2]], 'stats': 'ok'}
    assert cache.store(key, plan)
    assert cache.load(key) == plan
    # Written atomically: only the entry is left in the folder, no temporary file.
    assert os.listdir(tmp_path / 'plans') == [f'{key}.pkl']


def test_key_depends_on_every_part_and_on_the_code(tmp_path):
    a = PlanCache(str(tmp_path), fingerprint='code-a')
    b = PlanCache(str(tmp_path), fingerprint='code-b')
    key = a.key('task', 'aakd', 'settings')
    assert key == a.key('task', 'aakd', 'settings')
    assert key != a.key('task', 'kd', 'settings')
    assert key != a.key('task', 'aakd', 'other settings')
    assert key != b.key('task', 'aakd', 'settings')     # changed planner code: a miss
    # Parts are separated: ('ab', 'c') is not ('a', 'bc').
    assert a.key('ab', 'c') != a.key('a', 'bc')


def test_unreadable_entry_is_a_miss(tmp_path):
    cache = PlanCache(str(tmp_path), fingerprint='code')
    key = cache.key('task')
    (tmp_path / f'{key}.pkl').write_bytes(b'not a pickle')
    assert cache.load(key) is None
    assert 'unreadable' in cache.last_error


def test_unwritable_folder_is_reported_not_raised(tmp_path):
    blocker = tmp_path / 'file'
    blocker.write_text('a file where the folder should be')
    cache = PlanCache(str(blocker / 'plans'), fingerprint='code')
    assert not cache.store(cache.key('task'), {'plan': 1})
    assert 'not written' in cache.last_error


def test_source_fingerprint_is_stable():
    assert source_fingerprint() == source_fingerprint()
    assert len(source_fingerprint()) == 64


def test_state_digest_follows_the_numbers():
    import numpy as np

    from humanoid_actuators import load_default_battery, load_default_model
    from humanoid_planner.plan_cache import state_digest
    model, battery = load_default_model(), load_default_battery()
    assert state_digest(model, battery) == state_digest(load_default_model(), battery)

    class Holder:
        def __init__(self, values):
            self.values = np.asarray(values, dtype=float)
    assert state_digest(Holder([1.0, 2.0])) != state_digest(Holder([1.0, 2.5]))
