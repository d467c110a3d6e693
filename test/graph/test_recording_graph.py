"""Recorder and player over ROS: every graph type round trip, replay, and the 500 Hz load.

Each test runs its processes on a ROS domain id of its own (graph_harness.domain_id_for) and
kills their process groups when it ends. The publisher is test/support/sample_traffic.py, which
keeps the exact bytes it published. rmw (Fast DDS) pads every serialized message with zeros to
a multiple of 4 bytes on the wire, so a subscriber, and therefore the bag, sees the published
bytes plus that padding (``pad4``); from the bag on, bytes are identical.
"""
import contextlib
import os
import pickle
import re
import signal
import subprocess
import sys
import time

import pytest
import rclpy
import yaml
from graph_harness import domain_id_for
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message
from rosbags.highlevel import AnyReader
from rosgraph_msgs.msg import Clock

from humanoid_recording import ros_types
from humanoid_recording.bag_reader import Bag, read_bag
from sample_traffic import PROFILES

ROOT = os.path.abspath(os.path.join(os.path.dirname(__file__), '..', '..'))
TRAFFIC = os.path.join(ROOT, 'test', 'support', 'sample_traffic.py')
PARAMS = os.path.join(ROOT, 'config', 'recording.yaml')
LATCHED = ('/motion_plan', '/control_phase', '/execute_motion/_action/status', '/rosout')


def domain_id(k):
    """The ROS domain id of test k of the recording tests in this process."""
    return domain_id_for('recording', k)


def pad4(data):
    """The bytes a subscriber receives for ``data`` (rmw pads to a multiple of 4)."""
    return data + b'\x00' * (-len(data) % 4)


def env_for(domain, tmp_path):
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain), PYTHONUNBUFFERED='1',
               ROS_LOG_DIR=str(tmp_path / 'ros_log'))
    return env


@contextlib.contextmanager
def process_group():
    """Processes started for a test; every one's process group is killed at the end."""
    procs = []
    try:
        yield procs
    finally:
        for p in procs:
            if p.poll() is None:
                with contextlib.suppress(ProcessLookupError):
                    os.killpg(p.pid, signal.SIGKILL)
            with contextlib.suppress(subprocess.TimeoutExpired):
                p.wait(timeout=5)


def spawn(procs, module, args, domain, tmp_path, log_name):
    """Start ``python -m module args`` (``python module args`` for a .py path) in its own
    session; output to tmp_path/log_name."""
    log = open(tmp_path / log_name, 'w')
    program = [module] if module.endswith('.py') else ['-m', module]
    p = subprocess.Popen([sys.executable, *program, *args], env=env_for(domain, tmp_path),
                         stdout=log, stderr=subprocess.STDOUT, start_new_session=True,
                         cwd=str(tmp_path))
    procs.append(p)
    return p


def recorder_args(bag, *params):
    args = ['--ros-args', '--params-file', PARAMS, '-p', f'output:={bag}']
    for p in params:
        args += ['-p', p]
    return args


def start_recorder(procs, bag, domain, tmp_path, *params, log_name='recorder.log'):
    return spawn(procs, 'humanoid_recording.recorder_node', recorder_args(bag, *params),
                 domain, tmp_path, log_name)


def traffic(procs, domain, tmp_path, out, profile='stream', rate=500.0, duration=3.0,
            log_name='traffic.log', topics=None, recorder_log='recorder.log'):
    """Start sample_traffic; it publishes once the recorder logged every topic subscribed."""
    names = topics or list(PROFILES[profile])
    start_file = tmp_path / (log_name + '.go')
    extra = ['--topics', ','.join(topics)] if topics else []
    p = spawn(procs, TRAFFIC,
              ['--profile', profile, '--rate', str(rate), '--duration', str(duration),
               '--depth', '1000', '--wait-subscribers', '1', '--wait-timeout', '30',
               '--out', str(out), '--start-file', str(start_file), *extra],
              domain, tmp_path, log_name)
    # The recorder logs "recording <topic> [type]" when it subscribes: only then go (a
    # subscriber count alone may include a stale participant on this domain id).
    end = time.monotonic() + 30
    log = tmp_path / recorder_log
    while time.monotonic() < end:
        text = log.read_text() if log.exists() else ''
        if all(f'recording {t} [' in text for t in names):
            break
        time.sleep(0.05)
    start_file.touch()
    return p


def finish(p, sig=None, timeout=20.0):
    """Send ``sig`` (if any) and wait; returns the exit status (None if still running)."""
    if sig is not None and p.poll() is None:
        p.send_signal(sig)
    with contextlib.suppress(subprocess.TimeoutExpired):
        p.wait(timeout=timeout)
    return p.poll()


def published(path):
    with open(path, 'rb') as f:
        data = pickle.load(f)
    assert data['matched'], 'the recorder never subscribed to every sample topic'
    return data


class RawProbe:
    """A node in this process with raw subscriptions that keeps every received byte string."""

    def __init__(self, domain, topics_types):
        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=domain)
        self.node = Node('recording_probe', context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.received = {t: [] for t in topics_types}
        self.times = {t: [] for t in topics_types}
        for topic, type_name in topics_types.items():
            qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=5000,
                             reliability=ReliabilityPolicy.RELIABLE,
                             durability=(DurabilityPolicy.TRANSIENT_LOCAL if topic in LATCHED
                                         else DurabilityPolicy.VOLATILE))
            self.node.create_subscription(
                ros_types.import_message_class(type_name), topic,
                lambda data, topic=topic: self._on(topic, data), qos, raw=True)

    def _on(self, topic, data):
        self.received[topic].append(data)
        self.times[topic].append(time.monotonic())

    def spin_while(self, predicate, timeout):
        end = time.monotonic() + timeout
        while time.monotonic() < end and predicate():
            self.executor.spin_once(timeout_sec=0.05)

    def close(self):
        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)


@pytest.fixture(scope='module')
def all_types_bag(tmp_path_factory):
    """A bag of every graph type, recorded from sample_traffic and closed with SIGINT."""
    tmp_path = tmp_path_factory.mktemp('all_types')
    domain = domain_id(0)
    bag = tmp_path / 'bag'
    with process_group() as procs:
        rec = start_recorder(procs, bag, domain, tmp_path)
        pub = traffic(procs, domain, tmp_path, tmp_path / 'pub.pkl', profile='all', rate=200.0,
                      duration=1.5)
        assert finish(pub, timeout=45) == 0, (tmp_path / 'traffic.log').read_text()
        assert finish(rec, signal.SIGINT) == 0, (tmp_path / 'recorder.log').read_text()
    return bag, published(tmp_path / 'pub.pkl')['published'], domain


def play(procs, bag, domain, tmp_path, *params):
    args = ['--ros-args', '--params-file', PARAMS, '-p', f'bag:={bag}', '-p',
            'start_delay_s:=0.0', '-p', 'wait_for_subscribers_s:=15.0']
    for p in params:
        args += ['-p', p]
    return spawn(procs, 'humanoid_recording.player_node', args, domain, tmp_path,
                 'player.log')


def test_every_graph_type_is_recorded_byte_identical_with_its_qos(all_types_bag):
    bag, sent, _ = all_types_bag
    b = Bag(bag)
    assert not b.recovered  # closed with its summary after SIGINT
    series = read_bag(bag, decode=False)
    for topic, items in sent.items():
        want = [pad4(d) for _, d in items]
        got = series[topic].raw
        if topic == '/rosout':  # every node logs there too: ours in order among theirs
            it = iter(got)
            assert all(any(w == g for g in it) for w in want)
        else:
            assert got == want, topic
    meta = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    counts = {e['topic_metadata']['name']: e['message_count']
              for e in meta['topics_with_message_count']}
    assert counts == {t: len(s) for t, s in series.items()}
    assert meta['message_count'] == sum(counts.values())
    # Offered QoS as the publishers offered it; the latched topics stay latched.
    for topic in sent:
        qos = b.topics[topic].offered_qos_profiles
        assert qos and all(q['reliability'] == 'reliable' for q in qos), topic
        latched = all(q['durability'] == 'transient_local' for q in qos)
        assert latched == (topic in LATCHED), topic
        assert b.topics[topic].type_description_hash.startswith('RIHS01_')
    # rosbags reads the real recording too (the publishers' type hashes agree with it).
    with AnyReader([bag]) as reader:
        n = sum(1 for c, _, raw in reader.messages() if reader.deserialize(raw, c.msgtype))
    assert n == meta['message_count']
    # And every message decodes from the schemas in the file.
    decoded = read_bag(bag, topics=list(sent))
    assert decoded['/execute_motion/_action/feedback'].field('feedback.phase_name')[0] == \
        'FLIGHT'


def test_player_republishes_the_same_bytes_in_the_same_order(all_types_bag, tmp_path):
    bag, sent, domain = all_types_bag
    b = Bag(bag)
    series = read_bag(bag, decode=False)
    topics = {t: b.topics[t].type for t in sent if t != '/rosout'}  # others log there too
    probe = RawProbe(domain, topics)
    try:
        with process_group() as procs:
            player = play(procs, bag, domain, tmp_path, 'rate:=2.0',
                          f'topics:={list(topics)}')
            want = {t: len(series[t]) for t in topics}
            probe.spin_while(lambda: player.poll() is None and any(
                len(probe.received[t]) < want[t] for t in topics), timeout=40)
            probe.spin_while(lambda: any(len(probe.received[t]) < want[t] for t in topics),
                             timeout=1.0)
            assert finish(player, timeout=10) == 0, (tmp_path / 'player.log').read_text()
    finally:
        probe.close()
    for topic in topics:
        assert probe.received[topic] == series[topic].raw, topic
    # Recorded timing at rate 2 (the player's own account; this probe may lag behind).
    log = (tmp_path / 'player.log').read_text()
    played = float(re.search(r'played \d+ messages of .* in ([0-9.]+) s', log).group(1))
    first, last = b.time_range_ns()
    assert played == pytest.approx((last - first) * 1e-9 / 2.0, rel=0.25, abs=0.1)


def test_player_clock_from_log_times_replaces_the_bag_clock(all_types_bag, tmp_path):
    bag, _, domain = all_types_bag
    b = Bag(bag)
    first, last = b.time_range_ns()
    probe = RawProbe(domain, {'/clock': 'rosgraph_msgs/msg/Clock',
                              '/battery': 'sensor_msgs/msg/BatteryState'})
    try:
        with process_group() as procs:
            player = play(procs, bag, domain, tmp_path, 'publish_clock:=true',
                          'clock_hz:=50.0', "topics:=['/clock','/battery']",
                          'start_offset:=0.5')
            probe.spin_while(lambda: player.poll() is None, timeout=30)
            probe.spin_while(lambda: True, timeout=0.3)
            assert finish(player, timeout=5) == 0, (tmp_path / 'player.log').read_text()
    finally:
        probe.close()
    clocks = [deserialize_message(d, Clock).clock for d in probe.received['/clock']]
    ns = [c.sec * 10**9 + c.nanosec for c in clocks]
    # From the log times (system time here), not the recorded sim clock (1000 s): the bag's
    # /clock topic is not played. The first 0.5 s of the bag are skipped.
    start = first + 500_000_000
    assert len(ns) >= 0.8 * 50 * (last - start) * 1e-9 and ns == sorted(ns)
    assert start - 1_000_000 <= ns[0] and ns[-1] <= last + 50_000_000
    battery = read_bag(bag, topics=['/battery'], decode=False)['/battery']
    assert probe.received['/battery'] == [d for t, d in zip(battery.log_time_ns, battery.raw)
                                          if t >= start]


def test_player_loops_until_stopped(all_types_bag, tmp_path):
    bag, _, domain = all_types_bag
    raw = read_bag(bag, topics=['/battery'], decode=False)['/battery'].raw
    probe = RawProbe(domain, {'/battery': 'sensor_msgs/msg/BatteryState'})
    try:
        with process_group() as procs:
            player = play(procs, bag, domain, tmp_path, 'loop:=true', 'rate:=4.0',
                          "topics:=['/battery']")
            probe.spin_while(lambda: len(probe.received['/battery']) < 2 * len(raw) + 5,
                             timeout=30)
            assert player.poll() is None  # still looping
            assert finish(player, signal.SIGINT, timeout=10) == 0
    finally:
        probe.close()
    assert probe.received['/battery'][:2 * len(raw)] == raw + raw


def test_recorder_records_only_the_listed_topics_on_sim_time(tmp_path):
    domain = domain_id(1)
    bag = tmp_path / 'bag'
    with process_group() as procs:
        rec = start_recorder(procs, bag, domain, tmp_path, "topics:=['/clock','/battery']",
                             'use_sim_time:=true')
        pub = traffic(procs, domain, tmp_path, tmp_path / 'pub.pkl', profile='all', rate=100.0,
                      duration=0.5, topics=['/clock', '/battery'])
        assert finish(pub, timeout=45) == 0
        assert finish(rec, signal.SIGTERM) == 0, (tmp_path / 'recorder.log').read_text()
    # /rosout and /parameter_events exist in every graph but are not in the list.
    assert set(Bag(bag).topics) == {'/clock', '/battery'}
    # Log times on the sim clock (sample_traffic's /clock runs from 1000 s, its header stamps
    # too): receive time = the last /clock seen, a few ticks around the stamp (0 before the
    # first /clock).
    battery = read_bag(bag, topics=['/battery'], decode=False)['/battery']
    assert len(battery) == 50
    log, stamp = battery.log_time_s, battery.publish_time_s
    on_clock = log > 0
    assert on_clock.sum() >= len(log) - 2
    assert (abs(log[on_clock] - stamp[on_clock]) <= 0.05).all()


def test_recorder_keeps_up_with_three_500_hz_streams(tmp_path):
    """3 topics x 500 Hz x 3 s, reliable depth 1000: every message is in the bag."""
    domain = domain_id(2)
    bag = tmp_path / 'bag'
    with process_group() as procs:
        rec = start_recorder(procs, bag, domain, tmp_path)
        pub = traffic(procs, domain, tmp_path, tmp_path / 'pub.pkl', duration=3.0)
        assert finish(pub, timeout=45) == 0, (tmp_path / 'traffic.log').read_text()
        assert finish(rec, signal.SIGTERM) == 0, (tmp_path / 'recorder.log').read_text()
    data = published(tmp_path / 'pub.pkl')
    series = read_bag(bag, topics=list(data['published']), decode=False)
    total = 0
    for topic, items in data['published'].items():
        assert len(items) == 1500
        assert series[topic].raw == [pad4(d) for _, d in items], topic
        total += len(items)
    info = Bag(bag)
    assert not info.recovered  # SIGTERM closed it with its summary
    meta = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert {e['topic_metadata']['name']: e['message_count']
            for e in meta['topics_with_message_count']
            if e['topic_metadata']['name'] in data['published']} == {
                t: 1500 for t in data['published']}
    print(f'recorder sustained {total / data["elapsed"]:.0f} messages/s, lost 0 of {total}')
