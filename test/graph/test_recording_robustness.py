"""The recorder never loses or corrupts data: kill -9, an existing bag, a read-only or full disk.

Processes and domain ids as in test_recording_graph (whose helpers are used here). The disk
cases mount a small tmpfs (the machine runs tests as root); they are skipped where mount is
not allowed.
"""
import contextlib
import hashlib
import os
import random
import signal
import subprocess
import time

import pytest
import test_recording_graph as g
import yaml

from humanoid_recording.bag_reader import Bag, read_bag
from humanoid_recording.bag_writer import BagWriter

STREAMS = ('/robot_state', '/joint_states', '/joint_command')


@contextlib.contextmanager
def tmpfs(path, options):
    """A tmpfs mounted at ``path`` for the test (skips when mounting is not allowed)."""
    path.mkdir()
    result = subprocess.run(['mount', '-t', 'tmpfs', '-o', options, 'tmpfs', str(path)],
                            capture_output=True, text=True)
    if result.returncode != 0:
        pytest.skip(f'cannot mount a tmpfs here: {result.stderr.strip()}')
    try:
        yield path
    finally:
        subprocess.run(['umount', '-l', str(path)], capture_output=True)


def error_lines(log_path):
    return [ln for ln in log_path.read_text().splitlines() if '[ERROR]' in ln]


def test_kill_9_at_500_hz_leaves_a_readable_bag_missing_at_most_the_last_second(tmp_path):
    domain = g.domain_id(3)
    bag = tmp_path / 'bag'
    with g.process_group() as procs:
        rec = g.start_recorder(procs, bag, domain, tmp_path)
        pub = g.traffic(procs, domain, tmp_path, tmp_path / 'pub.pkl', duration=3.5)
        # Kill once the bag holds about a second of the streams (metadata is rewritten at
        # every flush), at a random phase of the flush cycle, while the publisher goes on.
        end = time.monotonic() + 30
        while time.monotonic() < end:
            with contextlib.suppress(OSError, yaml.YAMLError, TypeError, KeyError):
                meta = yaml.safe_load((bag / 'metadata.yaml').read_text())
                if meta['rosbag2_bagfile_information']['message_count'] > 1500:
                    break
            time.sleep(0.05)
        time.sleep(random.uniform(0.3, 0.8))
        os.killpg(rec.pid, signal.SIGKILL)
        killed_at = time.time()
        assert g.finish(pub, timeout=45) == 0, (tmp_path / 'traffic.log').read_text()
    sent = g.published(tmp_path / 'pub.pkl')['published']
    b = Bag(bag)
    assert b.recovered  # no summary: read through the recovery scan
    series = read_bag(bag, topics=list(STREAMS))
    lost = 0
    for topic in STREAMS:
        got = series[topic].raw
        before_kill = [g.pad4(d) for t, d in sent[topic] if t < killed_at]
        assert len(got) > 250, topic
        assert got == before_kill[:len(got)], topic  # what is there is intact, in order
        lost += len(before_kill) - len(got)
        assert len(before_kill) - len(got) <= 500, topic  # at most 1 s at 500 Hz
        assert len(series[topic].field('header.stamp')) == len(got)
    meta = yaml.safe_load((bag / 'metadata.yaml').read_text())  # written early and kept fresh
    assert meta['rosbag2_bagfile_information']['message_count'] > 0
    print(f'kill -9: {lost} of {lost + sum(len(series[t]) for t in STREAMS)} messages '
          'published before the kill were lost')


def test_an_existing_bag_is_an_error_and_stays_untouched(tmp_path):
    bag = tmp_path / 'bag'
    w = BagWriter(bag)
    w.add_topic('/clock', 'rosgraph_msgs/msg/Clock')
    w.write('/clock', 1, b'\x00\x01\x00\x00' + b'\x00' * 8)
    w.close()
    digest = {p.name: hashlib.sha256(p.read_bytes()).hexdigest() for p in bag.iterdir()}
    with g.process_group() as procs:
        rec = g.start_recorder(procs, bag, g.domain_id(4), tmp_path)
        assert g.finish(rec, timeout=20) == 1
    errors = error_lines(tmp_path / 'recorder.log')
    assert len(errors) == 1 and 'already exists' in errors[0], errors
    assert {p.name: hashlib.sha256(p.read_bytes()).hexdigest() for p in bag.iterdir()} == digest


def test_read_only_location_is_one_clear_error(tmp_path):
    with tmpfs(tmp_path / 'ro', 'ro,size=1m') as ro, g.process_group() as procs:
        rec = g.start_recorder(procs, ro / 'bag', g.domain_id(5), tmp_path)
        assert g.finish(rec, timeout=20) == 1
    errors = error_lines(tmp_path / 'recorder.log')
    assert len(errors) == 1 and 'Read-only file system' in errors[0], errors


def test_full_disk_stops_the_recorder_once_and_the_graph_keeps_running(tmp_path):
    domain = g.domain_id(6)
    with tmpfs(tmp_path / 'small', 'size=200k') as small, g.process_group() as procs:
        rec = g.start_recorder(procs, small / 'bag', domain, tmp_path)
        pub = g.traffic(procs, domain, tmp_path, tmp_path / 'pub.pkl', duration=3.0)
        # 200 kB hold well under a second of the three streams.
        assert g.finish(rec, timeout=40) == 1, (tmp_path / 'recorder.log').read_text()
        assert pub.poll() is None  # the publisher is not affected...
        assert g.finish(pub, timeout=45) == 0  # ...and publishes to the end
        errors = error_lines(tmp_path / 'recorder.log')
        assert len(errors) == 1 and 'No space left on device' in errors[0], errors
        sent = g.published(tmp_path / 'pub.pkl')['published']
        assert all(len(sent[t]) == 1500 for t in STREAMS)
        # What reached the disk is readable and intact.
        series = read_bag(small / 'bag', topics=list(STREAMS), decode=False)
        for topic in STREAMS:
            got = series[topic].raw
            assert got == [g.pad4(d) for _, d in sent[topic]][:len(got)], topic
        assert sum(len(series[t]) for t in STREAMS) > 0
