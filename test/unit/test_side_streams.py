"""The sim's side-stream thread (humanoid_sim.side_streams): every set published, in order, none
dropped; sets pooled; a failing publish reported, the rest still published; off the CPUs the
process is pinned to."""
import os
import threading
import time

import pytest

from humanoid_sim.side_streams import SideStreamPublisher, leave_pinned_cpus


class SlowPublisher:
    """Records what it is given (and on which CPUs), after a pause."""

    def __init__(self, log, name, pause=0.0):
        self.log, self.name, self.pause = log, name, pause

    def publish(self, message):
        time.sleep(self.pause)
        self.log.append((self.name, message['tick'], os.sched_getaffinity(0)))


def make_set():
    return {'a': {'tick': None}, 'b': {'tick': None}}


def test_every_set_is_published_in_order_even_when_the_thread_falls_behind():
    log, errors = [], []
    publisher = SideStreamPublisher({'a': SlowPublisher(log, 'a', 0.001),
                                     'b': SlowPublisher(log, 'b')}, make_set, errors.append,
                                    depth=2)
    for tick in range(50):
        messages = publisher.take()
        messages['a']['tick'] = messages['b']['tick'] = tick
        publisher.publish(messages)          # waits when two sets are queued
    publisher.close()
    assert [(name, tick) for name, tick, _ in log] == [
        (name, tick) for tick in range(50) for name in 'ab']
    assert not errors


def test_published_sets_are_reused_and_a_closed_publisher_refuses():
    made = []

    def make():
        made.append(make_set())
        return made[-1]
    publisher = SideStreamPublisher({'a': SlowPublisher([], 'a'), 'b': SlowPublisher([], 'b')},
                                    make, lambda error: None)
    for tick in range(20):
        messages = publisher.take()
        messages['a']['tick'] = messages['b']['tick'] = tick
        publisher.publish(messages)
        time.sleep(0.002)                    # the thread publishes it and pools it
    publisher.close()
    assert len(made) < 20
    with pytest.raises(RuntimeError, match='closed'):
        publisher.publish(make_set())


def test_a_failing_publish_is_reported_and_the_others_go_out():
    log, errors = [], []

    class Failing:
        def publish(self, message):
            raise RuntimeError('context invalid')
    publisher = SideStreamPublisher({'a': Failing(), 'b': SlowPublisher(log, 'b')}, make_set,
                                    errors.append)
    for tick in range(3):
        messages = publisher.take()
        messages['a']['tick'] = messages['b']['tick'] = tick
        publisher.publish(messages)
    publisher.close()
    assert [tick for _, tick, _ in log] == [0, 1, 2]
    assert len(errors) == 3 and 'context invalid' in str(errors[0])


def test_a_bad_depth_is_refused():
    with pytest.raises(ValueError, match='depth'):
        SideStreamPublisher({}, make_set, print, depth=0)


@pytest.mark.skipif((os.cpu_count() or 1) < 2, reason='needs two CPUs')
def test_the_thread_leaves_the_cpus_its_process_is_pinned_to():
    seen = {}

    def pinned_then_left():
        os.sched_setaffinity(0, {0})         # this thread only, as taskset pins a process
        leave_pinned_cpus()
        seen['cpus'] = os.sched_getaffinity(0)
    thread = threading.Thread(target=pinned_then_left)
    thread.start()
    thread.join()
    assert seen['cpus'] == set(range(os.cpu_count())) - {0}

    def unpinned():
        os.sched_setaffinity(0, set(range(os.cpu_count())))
        leave_pinned_cpus()
        seen['cpus'] = os.sched_getaffinity(0)
    thread = threading.Thread(target=unpinned)
    thread.start()
    thread.join()
    assert seen['cpus'] == set(range(os.cpu_count()))
