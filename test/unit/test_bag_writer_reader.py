"""Bag writer and reader without a ROS graph: round trip, other readers, safety, recovery."""
import errno
import math
import shutil
import struct

import numpy as np
import pytest
import yaml
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from rclpy.serialization import deserialize_message, serialize_message
from rosbags.highlevel import AnyReader

import sample_traffic as st
from humanoid_recording.bag_reader import (Bag, BagError, Ros2DecoderFactory, read_bag,
                                           scan_mcap)
from humanoid_recording.bag_writer import (BagExistsError, BagWriteError, BagWriter,
                                           header_stamp_ns, qos_profiles_from_yaml,
                                           qos_profiles_to_yaml)

QOS = [{'history': 'unknown', 'depth': 0, 'reliability': 'reliable',
        'durability': 'transient_local', 'deadline': {'sec': 9223372036, 'nsec': 854775807},
        'lifespan': {'sec': 9223372036, 'nsec': 854775807}, 'liveliness': 'automatic',
        'liveliness_lease_duration': {'sec': 9223372036, 'nsec': 854775807},
        'avoid_ros_namespace_conventions': False}]

# Every type the graph uses, on its topic: (type name, factory, message class).
TOPICS = {
    '/robot_state': ('humanoid_msgs/msg/RobotState', st.robot_state, st.RobotState),
    '/joint_states': ('sensor_msgs/msg/JointState', st.joint_state, st.JointState),
    '/joint_command': ('humanoid_msgs/msg/JointCommand', st.joint_command, st.JointCommand),
    '/actuator_state': ('humanoid_msgs/msg/ActuatorState', st.actuator_state,
                        st.ActuatorState),
    '/motion_plan': ('humanoid_msgs/msg/MotionPlan', st.motion_plan, st.MotionPlan),
    '/mpc_solution': ('humanoid_msgs/msg/MpcSolution', st.mpc_solution, st.MpcSolution),
    '/control_phase': ('humanoid_msgs/msg/ControlPhase', st.control_phase, st.ControlPhase),
    '/odom': ('nav_msgs/msg/Odometry', st.odometry, st.Odometry),
    '/battery': ('sensor_msgs/msg/BatteryState', st.battery, st.BatteryState),
    '/clock': ('rosgraph_msgs/msg/Clock', st.clock, st.Clock),
    '/rosout': ('rcl_interfaces/msg/Log', st.log, st.Log),
    '/execute_motion/_action/feedback': ('humanoid_msgs/action/ExecuteMotion_FeedbackMessage',
                                         st.feedback, st.ExecuteMotion.Impl.FeedbackMessage),
    '/execute_motion/_action/status': ('action_msgs/msg/GoalStatusArray', st.goal_status,
                                       st.GoalStatusArray),
}
N = 20
T0 = 1_700_000_000_000_000_000


def _write_all(bag_dir, compression='zstd', flush_every=None, close=True, n=N):
    """Write n messages of every topic; returns (writer, {topic: [(log, bytes)]})."""
    w = BagWriter(bag_dir, compression=compression)
    for topic, (type_name, _, _) in TOPICS.items():
        w.add_topic(topic, type_name, qos_profiles_to_yaml(QOS))
    written = {t: [] for t in TOPICS}
    for i in range(n):
        for k, (topic, (_, factory, _)) in enumerate(TOPICS.items()):
            log = T0 + i * 2_000_000 + k * 1000
            data = serialize_message(factory(i, 1000.0 + i * 0.002))
            w.write(topic, log, data)
            written[topic].append((log, data))
        if flush_every and (i + 1) % flush_every == 0:
            w.flush()
    if close:
        w.close()
    return w, written


@pytest.fixture(scope='module')
def bag(tmp_path_factory):
    path = tmp_path_factory.mktemp('bags') / 'run_all'
    _, written = _write_all(path)
    return path, written


def test_round_trip_every_type_byte_identical_with_times(bag):
    path, written = bag
    series = read_bag(path)
    assert set(series) == set(TOPICS)
    for topic, items in written.items():
        s = series[topic]
        assert s.type == TOPICS[topic][0]
        assert s.raw == [d for _, d in items]
        assert s.log_time_ns.tolist() == [t for t, _ in items]
        cls = TOPICS[topic][2]
        msgs = [deserialize_message(d, cls) for _, d in items]
        if hasattr(msgs[0], 'header'):
            # publish time = the header stamp (sim time), log time = receive time
            stamps = [m.header.stamp.sec * 10**9 + m.header.stamp.nanosec for m in msgs]
            assert s.publish_time_ns.tolist() == stamps
        else:
            assert s.publish_time_ns.tolist() == s.log_time_ns.tolist()
    rs = series['/robot_state']
    assert rs.field('joint_position').shape == (N, st.NUM_JOINTS)
    np.testing.assert_allclose(rs.field('base_pose.position.z'),
                               [0.6 + 0.1 * math.sin(0.01 * i) for i in range(N)])
    np.testing.assert_allclose(rs.publish_time_s, 1000.0 + 0.002 * np.arange(N), atol=1e-9)


def test_metadata_is_rosbag2_jazzy_layout(bag):
    path, written = bag
    meta = yaml.safe_load((path / 'metadata.yaml').read_text())
    info = meta['rosbag2_bagfile_information']
    assert list(info) == ['version', 'storage_identifier', 'duration', 'starting_time',
                          'message_count', 'topics_with_message_count', 'compression_format',
                          'compression_mode', 'relative_file_paths', 'files', 'custom_data',
                          'ros_distro']
    assert info['version'] == 9 and info['storage_identifier'] == 'mcap'
    assert info['ros_distro'] == 'jazzy'
    assert info['relative_file_paths'] == ['run_all_0.mcap']
    total = sum(len(v) for v in written.values())
    assert info['message_count'] == total == info['files'][0]['message_count']
    first = min(t for v in written.values() for t, _ in v)
    last = max(t for v in written.values() for t, _ in v)
    assert info['starting_time'] == {'nanoseconds_since_epoch': first}
    assert info['duration'] == {'nanoseconds': last - first}
    for entry in info['topics_with_message_count']:
        tm = entry['topic_metadata']
        assert list(tm) == ['name', 'type', 'serialization_format', 'offered_qos_profiles',
                            'type_description_hash']
        assert tm['serialization_format'] == 'cdr'
        assert isinstance(tm['offered_qos_profiles'], str)  # a YAML string, as rosbag2
        assert qos_profiles_from_yaml(tm['offered_qos_profiles']) == QOS
        assert tm['type_description_hash'].startswith('RIHS01_')
        assert entry['message_count'] == N


def test_mcap_file_profile_schemas_channels_and_summary(bag):
    path, _ = bag
    with open(path / 'run_all_0.mcap', 'rb') as f:
        reader = make_reader(f)
        assert reader.get_header().profile == 'ros2'
        summary = reader.get_summary()
        assert summary.statistics.message_count == N * len(TOPICS)
        assert len(summary.chunk_indexes) >= 1
        for channel in summary.channels.values():
            schema = summary.schemas[channel.schema_id]
            assert channel.message_encoding == 'cdr' and schema.encoding == 'ros2msg'
            assert schema.name == TOPICS[channel.topic][0]
            assert qos_profiles_from_yaml(channel.metadata['offered_qos_profiles']) == QOS
            assert channel.metadata['topic_type_hash'].startswith('RIHS01_')
        rosbag2 = [m for m in reader.iter_metadata() if m.name == 'rosbag2']
        assert 'serialized_metadata' in rosbag2[0].metadata


def test_mcap_ros2_decodes_every_message_from_the_schemas(bag):
    path, written = bag
    stock, ours = DecoderFactory(), Ros2DecoderFactory()
    with open(path / 'run_all_0.mcap', 'rb') as f:
        seen = {}
        for schema, channel, message in make_reader(f).iter_messages():
            if schema.name.endswith('_FeedbackMessage'):
                # Stock mcap_ros2 0.6 rejects the type *name* (not the text); ours renames it.
                decoder = ours.decoder_for(channel.message_encoding, schema)
            else:
                decoder = stock.decoder_for(channel.message_encoding, schema)
            seen.setdefault(channel.topic, []).append(decoder(message.data))
    assert {t: len(v) for t, v in seen.items()} == {t: N for t in TOPICS}
    assert seen['/robot_state'][3].control_tick == 3
    assert list(seen['/robot_state'][3].joint_position) == pytest.approx(st._arr(3))
    assert seen['/execute_motion/_action/feedback'][2].feedback.phase_time == \
        pytest.approx(0.2)
    assert seen['/motion_plan'][0].knots[4].contact_force[3].z == 53.0
    assert seen['/clock'][1].clock.nanosec == 2_000_000


def test_rosbags_anyreader_deserialises_every_message(bag):
    path, written = bag
    counts = {}
    with AnyReader([path]) as reader:
        for connection, _timestamp, raw in reader.messages():
            msg = reader.deserialize(raw, connection.msgtype)
            counts[connection.topic] = counts.get(connection.topic, 0) + 1
            if connection.topic == '/control_phase':
                assert msg.phase_name == 'FLIGHT'
            if connection.topic == '/execute_motion/_action/feedback':
                assert msg.feedback.phase_name == 'FLIGHT'
                assert list(msg.goal_id.uuid) == list(range(16))
    assert counts == {t: N for t in TOPICS}


@pytest.mark.parametrize('compression', ['zstd', 'lz4', 'none'])
def test_compressions(tmp_path, compression):
    _, written = _write_all(tmp_path / f'bag_{compression}', compression=compression, n=5)
    series = read_bag(tmp_path / f'bag_{compression}', topics=['/joint_command'])
    assert series['/joint_command'].raw == [d for _, d in written['/joint_command']]
    with open(tmp_path / f'bag_{compression}' / f'bag_{compression}_0.mcap', 'rb') as f:
        chunk = make_reader(f).get_summary().chunk_indexes[0]
    assert chunk.compression == ('' if compression == 'none' else compression)


def test_an_existing_bag_is_never_overwritten(bag, tmp_path):
    path, _ = bag
    before = {p.name: p.read_bytes() for p in path.iterdir()}
    with pytest.raises(BagExistsError, match='already exists'):
        BagWriter(path)
    assert {p.name: p.read_bytes() for p in path.iterdir()} == before
    # An empty folder may be used (made beforehand, e.g. by a run script).
    (tmp_path / 'empty').mkdir()
    BagWriter(tmp_path / 'empty').close()
    # And a file that appears between the check and the open is not truncated either.
    (tmp_path / 'race').mkdir()

    def opener(name, mode):
        with open(name, 'wb') as f:
            f.write(b'precious')
        return open(name, mode)
    with pytest.raises(BagExistsError):
        BagWriter(tmp_path / 'race', open_file=opener)
    assert (tmp_path / 'race' / 'race_0.mcap').read_bytes() == b'precious'


def test_full_disk_is_one_clear_error_and_the_writer_stops(tmp_path):
    # /dev/full fails every write with ENOSPC, like a full disk; _DevFull once the header is in.
    with pytest.raises(BagWriteError, match='No space left on device'):
        BagWriter(tmp_path / 'full_at_start', open_file=lambda name, mode: open('/dev/full',
                                                                                'wb'))
    w = BagWriter(tmp_path / 'full', open_file=lambda name, mode: _DevFull())
    w.add_topic('/clock', 'rosgraph_msgs/msg/Clock')
    w.write('/clock', 1, serialize_message(st.clock(0, 1.0)))
    with pytest.raises(BagWriteError, match='No space left on device'):
        w.flush()
    assert w.failed
    with pytest.raises(BagWriteError, match='unusable after an earlier error'):
        w.write('/clock', 2, b'')
    w.abort()


class _DevFull:
    """A file object with room for the MCAP header only: then writes fail with ENOSPC."""

    def __init__(self, room=200):
        self._f = open('/dev/null', 'wb')
        self.written = 0
        self.room = room

    def write(self, data):
        if self.written + len(data) > self.room:
            raise OSError(errno.ENOSPC, 'No space left on device')
        self.written += len(data)
        return len(data)

    def flush(self):
        pass

    def tell(self):
        return self.written

    def close(self):
        self._f.close()


def test_unwritable_location_is_one_clear_error(tmp_path):
    def denied(name, mode):
        raise PermissionError(errno.EACCES, 'Permission denied', name)
    with pytest.raises(BagWriteError, match='cannot create bag .*Permission denied'):
        BagWriter(tmp_path / 'denied', open_file=denied)
    with pytest.raises(BagWriteError, match='cannot create bag'):
        BagWriter('/proc/no_bags_here/bag')


def test_truncated_file_is_read_through_the_recovery_scan(tmp_path):
    """A killed recorder: no summary, the last chunk cut anywhere; all complete chunks read."""
    src = tmp_path / 'killed'
    w, written = _write_all(src, flush_every=4, close=False)  # flushed chunks of 4 ticks
    w.abort()
    mcap = src / 'killed_0.mcap'
    data = mcap.read_bytes()
    order = sorted(((t, topic, d) for topic, v in written.items() for t, d in v))
    # Chunk boundaries: a cut inside chunk k keeps chunks 0..k-1 (4 ticks each).
    records = list(scan_mcap(mcap))
    assert sum(1 for r in records if type(r).__name__ == 'Message') == len(order)
    for cut in sorted({len(data), len(data) - 1, len(data) // 2, len(data) // 3, 200, 40}):
        dst = tmp_path / f'cut_{cut}'
        dst.mkdir()
        shutil.copy(src / 'metadata.yaml', dst / 'metadata.yaml')
        (dst / 'killed_0.mcap').write_bytes(data[:cut])
        b = Bag(dst)
        assert b.recovered
        got = [m for m in b.messages()]
        # A prefix of what was written, whole ticks of 4 (complete chunks only).
        assert [(m.log_time_ns, m.topic, m.data) for m in got] == order[:len(got)]
        assert len(got) % (4 * len(TOPICS)) == 0
        if cut == len(data):
            assert len(got) == len(order)
        if cut > 0.5 * len(data):
            assert len(got) >= 0.3 * len(order)
        series = read_bag(dst, topics=['/robot_state'])  # decodes through the same path
        assert len(series['/robot_state']) == len(got) // len(TOPICS)


def test_kill_before_metadata_update_still_reads(tmp_path):
    src = tmp_path / 'nometa'
    w, written = _write_all(src, flush_every=5, close=False)
    w.abort()
    (src / 'metadata.yaml').unlink()  # a folder with only the .mcap file
    series = read_bag(src, decode=False)
    assert len(series['/odom']) == N


def test_not_a_bag_is_one_clear_error(tmp_path):
    with pytest.raises(BagError, match='does not exist'):
        Bag(tmp_path / 'missing')
    (tmp_path / 'empty').mkdir()
    with pytest.raises(BagError, match='not a rosbag2 bag'):
        read_bag(tmp_path / 'empty')
    (tmp_path / 'x.mcap').write_bytes(b'hello')
    with pytest.raises(BagError, match='not an MCAP file'):
        read_bag(tmp_path / 'x.mcap')
    (tmp_path / 'bad').mkdir()
    (tmp_path / 'bad' / 'metadata.yaml').write_text('just: text\n')
    with pytest.raises(BagError, match='not rosbag2 metadata'):
        read_bag(tmp_path / 'bad')


def test_field_paths(bag):
    path, _ = bag
    s = read_bag(path, topics=['/motion_plan', '/robot_state'])
    plan = s['/motion_plan']
    assert plan.field('knots[1].time').tolist() == pytest.approx([0.02] * N)
    assert plan.field('knots.time').shape == (N, 5)  # a name after a list maps over it
    assert plan.field('knots[0].contact_force.z').shape == (N, 4)
    assert plan.field('header.stamp')[0] == pytest.approx(1000.0)  # Time -> seconds
    assert s['/robot_state'].field('foot_contact').dtype == bool
    with pytest.raises(BagError, match='no field'):
        plan.field('knots[0].nothing')
    with pytest.raises(BagError, match='ragged'):
        s['/robot_state'].field('non_foot_contact_bodies')
    with pytest.raises(BagError, match='bad field path'):
        plan.field('a..b')
    raw_only = read_bag(path, topics=['/robot_state'], decode=False)['/robot_state']
    with pytest.raises(BagError, match='not decoded'):
        raw_only.field('control_tick')


def test_header_stamp_in_both_endiannesses():
    body = struct.pack('<iI', 12, 345)
    assert header_stamp_ns(b'\x00\x01\x00\x00' + body + b'\x00' * 4) == 12_000_000_345
    body = struct.pack('>iI', 12, 345)
    assert header_stamp_ns(b'\x00\x00\x00\x00' + body + b'\x00' * 4) == 12_000_000_345
    assert header_stamp_ns(b'\x00\x01') is None


@pytest.mark.parametrize('recovered', [False, True])
def test_a_log_time_window_reads_only_the_messages_logged_in_it(tmp_path, recovered):
    path = tmp_path / 'window'
    w, written = _write_all(path, flush_every=5, close=not recovered)
    if recovered:
        w.abort()                            # no summary: the recovery scan's filter
    start, end = T0 + 5 * 2_000_000, T0 + 12 * 2_000_000
    for decode in (True, False):
        series = read_bag(path, topics=['/robot_state', '/odom'], decode=decode,
                          start_ns=start, end_ns=end)
        for topic in ('/robot_state', '/odom'):
            expected = [(t, d) for t, d in written[topic] if start <= t < end]
            assert series[topic].log_time_ns.tolist() == [t for t, _ in expected]
            assert series[topic].raw == [d for _, d in expected]
            assert len(series[topic].messages) == (len(expected) if decode else 0)
