"""Read rosbag2 MCAP bags into per-topic arrays, decoding with the schemas in the file (no ROS).

Typical use, for evaluation and plots::

    from humanoid_recording.bag_reader import read_bag
    bag = read_bag('runs/backflip_01', topics=['/robot_state'])
    rs = bag['/robot_state']
    t = rs.publish_time_s                      # header stamps (sim time), s
    z = rs.field('base_pose.position.z')       # shape (N,)
    q = rs.field('joint_position')             # shape (N, joints)

Messages are decoded by ``mcap_ros2`` from the ``ros2msg`` schemas stored in the bag, never with
the project's Python classes, so a bag stays readable when the messages change later.

A bag whose recorder was killed (no MCAP summary, maybe a cut-off last chunk) is read through a
recovery path: the file is scanned record by record from the start and everything up to the
first incomplete record is returned (:func:`scan_mcap`). :attr:`Bag.recovered` tells when that
happened.
"""

from __future__ import annotations

import io
import os
import re
import struct
from collections import Counter
from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from mcap.data_stream import ReadDataStream
from mcap.exceptions import McapError
from mcap.opcode import Opcode
from mcap.reader import make_reader
from mcap.records import Channel, Chunk, Message, Schema
from mcap.stream_reader import breakup_chunk
from mcap_ros2.decoder import DecoderFactory as _McapRos2DecoderFactory

from humanoid_recording.bag_writer import METADATA_FILE, YAML_LOADER, qos_profiles_from_yaml

MCAP_MAGIC = b'\x89MCAP0\r\n'
_VALID_NAME = re.compile(r'^[A-Z][A-Za-z0-9]*$')
_ACCEPTED_SUFFIXES = ('_Request', '_Response', '_Goal', '_Result', '_Feedback')


class BagError(Exception):
    """The path is not a readable rosbag2 bag (or MCAP file)."""


@dataclass(frozen=True)
class TopicInfo:
    """A topic of a bag."""

    name: str
    type: str
    offered_qos_profiles: list[dict[str, Any]]
    type_description_hash: str
    message_count: int


@dataclass(frozen=True)
class BagMessage:
    """One recorded message, as serialized bytes."""

    topic: str
    type: str
    log_time_ns: int
    publish_time_ns: int
    data: bytes
    sequence: int = 0


@dataclass
class TopicSeries:
    """The messages of one topic as arrays (times) and a list (decoded messages)."""

    topic: str
    type: str
    log_time_ns: np.ndarray
    publish_time_ns: np.ndarray
    raw: list[bytes] = field(repr=False)
    messages: list[Any] = field(repr=False)

    @property
    def log_time_s(self) -> np.ndarray:
        """Receive times (the recorder's clock), s."""
        return self.log_time_ns.astype(np.float64) * 1e-9

    @property
    def publish_time_s(self) -> np.ndarray:
        """Header stamps for stamped types, else the receive times, s."""
        return self.publish_time_ns.astype(np.float64) * 1e-9

    def __len__(self) -> int:
        return len(self.raw)

    def field(self, path: str) -> np.ndarray:
        """A field of every message as an array, e.g. ``'base_pose.position.z'`` -> (N,),
        ``'joint_position'`` -> (N, n), ``'knots[0].time'``, ``'knots.time'`` (over a list).

        builtin_interfaces/Time and Duration values become float seconds.
        """
        if not self.messages and self.raw:
            raise BagError(f'{self.topic}: messages were not decoded (read with decode=True)')
        tokens = _parse_field_path(path)
        try:
            values = [_resolve(m, tokens) for m in self.messages]
        except (AttributeError, IndexError, TypeError) as exc:
            raise BagError(f'{self.topic}: no field {path!r} in {self.type}: {exc}') from None
        try:
            return np.asarray(values)
        except ValueError as exc:
            raise BagError(f'{self.topic}: field {path!r} is ragged (lengths differ between '
                           f'messages): {exc}') from None


class Ros2DecoderFactory(_McapRos2DecoderFactory):
    """mcap_ros2's CDR decoder factory, also for rosidl-generated type names.

    mcap_ros2 (0.6) rejects type names like ``ExecuteMotion_FeedbackMessage`` (its vendored
    name check allows only the ``_Request/_Response/_Goal/_Result/_Feedback`` suffixes). For
    those schemas the names are rewritten without underscores before parsing; the data layout
    does not depend on names.
    """

    def decoder_for(self, message_encoding: str, schema: Schema | None):  # noqa: D102
        try:
            return super().decoder_for(message_encoding, schema)
        except Exception:  # noqa: BLE001 - fall back to the renamed schema below
            if schema is None or not _needs_renaming(schema.name):
                raise
        renamed = Schema(id=schema.id, name=_rename_type(schema.name),
                         encoding=schema.encoding,
                         data=_rename_types_in_text(schema.data.decode()).encode())
        decoder = super().decoder_for(message_encoding, renamed)
        self._decoders[schema.id] = decoder
        return decoder


class Bag:
    """An opened bag: a rosbag2 folder (``metadata.yaml`` + MCAP files) or one MCAP file.

    :raises BagError: when the path is not a bag.
    """

    def __init__(self, path: str | os.PathLike) -> None:
        self.path = Path(path)
        self.metadata: dict[str, Any] | None = None
        self.files = self._find_files()
        self._summaries = {p: _read_summary(p) for p in self.files}
        self._scan_cache: dict[Path, tuple] = {}
        self.topics = self._collect_topics()

    @property
    def recovered(self) -> bool:
        """Whether a file had no summary (recorder killed) and is read by scanning."""
        return any(s is None for s in self._summaries.values())

    def time_range_ns(self) -> tuple[int, int]:
        """First and last log time over all files (0, 0 for an empty bag)."""
        starts, ends = [], []
        for p, summary in self._summaries.items():
            stats = summary.statistics if summary is not None else None
            if stats is not None and stats.message_count:
                starts.append(stats.message_start_time)
                ends.append(stats.message_end_time)
            elif summary is None:
                times = [m.log_time for m in self._scan_messages(p)]
                if times:
                    starts.append(min(times))
                    ends.append(max(times))
        return (min(starts), max(ends)) if starts else (0, 0)

    def messages(self, topics: Iterable[str] | None = None, start_ns: int | None = None,
                 log_time_order: bool = True, end_ns: int | None = None) -> Iterator[BagMessage]:
        """The messages (serialized), in log-time order (ties: file order), optionally only
        some topics and from ``start_ns`` on (and before ``end_ns``)."""
        wanted = set(topics) if topics is not None else None
        if wanted is not None and not wanted:
            return
        for raw, schema, channel in self._iter_raw(wanted, start_ns, log_time_order, end_ns):
            yield BagMessage(channel.topic, schema.name if schema else
                             self._type_of(channel.topic), raw.log_time, raw.publish_time,
                             bytes(raw.data), raw.sequence)

    def decoded(self, topics: Iterable[str] | None = None, start_ns: int | None = None,
                end_ns: int | None = None) -> Iterator[tuple[BagMessage, Any]]:
        """Like :meth:`messages`, with each message decoded from the bag's schema; only those
        logged in [start_ns, end_ns) when given."""
        factory = Ros2DecoderFactory()
        decoders: dict[int, Any] = {}
        wanted = set(topics) if topics is not None else None
        if wanted is not None and not wanted:
            return
        for raw, schema, channel in self._iter_raw(wanted, start_ns, True, end_ns):
            decoder = decoders.get(channel.id)
            if decoder is None:
                try:
                    decoder = factory.decoder_for(channel.message_encoding, schema)
                except Exception as exc:  # noqa: BLE001 - report which schema failed
                    raise BagError(f'{self.path}: cannot decode {channel.topic} with its '
                                   f'schema {schema.name if schema else None}: {exc}') from exc
                if decoder is None:
                    raise BagError(f'{self.path}: {channel.topic} has no ros2msg schema')
                decoders[channel.id] = decoder
            msg = BagMessage(channel.topic, schema.name if schema else '', raw.log_time,
                             raw.publish_time, bytes(raw.data), raw.sequence)
            yield msg, decoder(raw.data)

    # -- internals ------------------------------------------------------------------------

    def _find_files(self) -> list[Path]:
        p = self.path
        if p.is_file():
            if not _has_magic(p):
                raise BagError(f'{p} is not an MCAP file')
            return [p]
        if not p.is_dir():
            raise BagError(f'{p} does not exist (expected a bag folder or an .mcap file)')
        meta = p / METADATA_FILE
        if meta.is_file():
            try:
                info = yaml.load(meta.read_text(encoding='utf-8'), Loader=YAML_LOADER)
                self.metadata = info['rosbag2_bagfile_information']
                names = list(self.metadata.get('relative_file_paths') or [])
            except (yaml.YAMLError, KeyError, TypeError) as exc:
                raise BagError(f'{meta} is not rosbag2 metadata: {exc}') from None
            if self.metadata.get('storage_identifier') not in (None, 'mcap'):
                raise BagError(f'{p}: storage {self.metadata.get("storage_identifier")!r} is '
                               'not supported (only mcap)')
            files = [p / n for n in names if (p / n).is_file()]
        else:
            files = sorted(p.glob('*.mcap'))
        if not files:
            raise BagError(f'{p} is not a rosbag2 bag: no metadata.yaml with MCAP files and '
                           'no .mcap file in it')
        for f in files:
            if not _has_magic(f):
                raise BagError(f'{f} is not an MCAP file')
        return files

    def _channels(self, path: Path) -> tuple[dict[int, Schema], dict[int, Channel]]:
        summary = self._summaries[path]
        if summary is not None:
            return summary.schemas, summary.channels
        schemas, channels, _ = self._scan(path)
        return schemas, channels

    def _scan(self, path: Path) -> tuple[dict[int, Schema], dict[int, Channel], list[Message]]:
        """One recovery scan of a file without summary, kept for the life of the Bag."""
        if path not in self._scan_cache:
            schemas: dict[int, Schema] = {}
            channels: dict[int, Channel] = {}
            messages: list[Message] = []
            for rec in scan_mcap(path):
                if isinstance(rec, Message):
                    messages.append(rec)
                elif isinstance(rec, Schema):
                    schemas[rec.id] = rec
                elif isinstance(rec, Channel):
                    channels[rec.id] = rec
            self._scan_cache[path] = (schemas, channels, messages)
        return self._scan_cache[path]

    def _collect_topics(self) -> dict[str, TopicInfo]:
        """Topics from metadata.yaml, completed and counted from the MCAP files themselves
        (metadata of a killed recorder may lag behind the file)."""
        info: dict[str, dict[str, Any]] = {}
        for entry in (self.metadata or {}).get('topics_with_message_count') or []:
            tm = entry['topic_metadata']
            info[tm['name']] = {'type': tm['type'],
                                'qos': qos_profiles_from_yaml(tm.get('offered_qos_profiles')),
                                'hash': tm.get('type_description_hash', '')}
        counts: Counter = Counter()
        for p in self.files:
            schemas, channels = self._channels(p)
            summary = self._summaries[p]
            if summary is not None and summary.statistics is not None:
                per_channel = dict(summary.statistics.channel_message_counts)
            else:
                per_channel = Counter(m.channel_id for m in self._scan_messages(p))
            for ch in channels.values():
                schema = schemas.get(ch.schema_id)
                entry = info.setdefault(ch.topic, {'type': '', 'qos': [], 'hash': ''})
                entry['type'] = schema.name if schema else entry['type']
                entry['qos'] = qos_profiles_from_yaml(
                    ch.metadata.get('offered_qos_profiles', '')) or entry['qos']
                entry['hash'] = ch.metadata.get('topic_type_hash', '') or entry['hash']
                counts[ch.topic] += per_channel.get(ch.id, 0)
        return {name: TopicInfo(name, e['type'], e['qos'], e['hash'], counts[name])
                for name, e in info.items()}

    def _type_of(self, topic: str) -> str:
        info = self.topics.get(topic)
        return info.type if info else ''

    def _scan_messages(self, path: Path) -> list[Message]:
        return self._scan(path)[2]

    def _iter_raw(self, wanted: set[str] | None, start_ns: int | None,
                  log_time_order: bool, end_ns: int | None = None
                  ) -> Iterator[tuple[Message, Schema | None, Channel]]:
        for p in self.files:
            schemas, channels = self._channels(p)
            if self._summaries[p] is not None:
                with open(p, 'rb') as f:
                    reader = make_reader(f)
                    for schema, channel, msg in reader.iter_messages(
                            topics=sorted(wanted) if wanted is not None else None,
                            starting_at=start_ns, ending_before=end_ns,
                            log_time_order=log_time_order):
                        yield msg, schema, channel
                continue
            found = []
            for msg in self._scan_messages(p):
                channel = channels.get(msg.channel_id)
                if channel is None or (wanted is not None and channel.topic not in wanted):
                    continue
                if start_ns is not None and msg.log_time < start_ns:
                    continue
                if end_ns is not None and msg.log_time >= end_ns:
                    continue
                found.append((msg, schemas.get(channel.schema_id), channel))
            if log_time_order:
                found.sort(key=lambda item: item[0].log_time)  # stable: ties keep file order
            yield from found


def read_bag(path: str | os.PathLike, topics: Iterable[str] | None = None,
             decode: bool = True, start_ns: int | None = None,
             end_ns: int | None = None) -> dict[str, TopicSeries]:
    """Load a bag into one :class:`TopicSeries` per topic (all topics, or ``topics``).

    :param decode: decode every message (slower); without it only times and bytes are read.
    :param start_ns: only the messages logged at or after this time (ns), if given.
    :param end_ns: only the messages logged before this time (ns), if given.
    :raises BagError: when the path is not a bag or a message does not decode.
    """
    bag = Bag(path)
    names = list(topics) if topics is not None else list(bag.topics)
    missing = [t for t in names if t not in bag.topics]
    if missing:
        raise BagError(f'{path}: no topic {missing} (topics: {sorted(bag.topics)})')
    cols: dict[str, tuple[list, list, list, list]] = {t: ([], [], [], []) for t in names}
    source = (bag.decoded(names, start_ns, end_ns) if decode else
              ((m, None) for m in bag.messages(names, start_ns, end_ns=end_ns)))
    for msg, value in source:
        lt, pt, raw, decoded = cols[msg.topic]
        lt.append(msg.log_time_ns)
        pt.append(msg.publish_time_ns)
        raw.append(msg.data)
        if decode:
            decoded.append(value)
    return {t: TopicSeries(t, bag.topics[t].type, np.asarray(c[0], dtype=np.int64),
                           np.asarray(c[1], dtype=np.int64), c[2], c[3])
            for t, c in cols.items()}


def scan_mcap(path: str | os.PathLike) -> Iterator[Schema | Channel | Message]:
    """The schemas, channels and messages of an MCAP file in file order, summary or not.

    The recovery path for files that were never closed: records are read one after another
    and the scan ends quietly at the first record that is incomplete or damaged (the part a
    kill cut off); chunks are checked against their CRC.
    """
    with open(path, 'rb') as f:
        size = os.fstat(f.fileno()).st_size
        if f.read(len(MCAP_MAGIC)) != MCAP_MAGIC:
            raise BagError(f'{path} is not an MCAP file')
        while True:
            head = f.read(9)
            if len(head) < 9:
                return
            opcode, length = struct.unpack('<BQ', head)
            if opcode == 0 or length > size - f.tell():
                return  # zero fill or a record cut off
            body = f.read(length)
            if len(body) < length:
                return
            try:
                records = _parse_record(opcode, body)
            except (McapError, ValueError, struct.error, EOFError, UnicodeDecodeError,
                    RuntimeError):
                return  # a damaged record: stop at the last good one
            if records is None:
                return  # footer: the end
            yield from records


def _parse_record(opcode: int, body: bytes) -> list | None:
    stream = ReadDataStream(io.BytesIO(body))
    if opcode == Opcode.SCHEMA:
        return [Schema.read(stream)]
    if opcode == Opcode.CHANNEL:
        return [Channel.read(stream)]
    if opcode == Opcode.MESSAGE:
        return [Message.read(stream, len(body))]
    if opcode == Opcode.CHUNK:
        chunk = Chunk.read(stream)
        return [r for r in breakup_chunk(chunk, validate_crc=True)
                if isinstance(r, (Schema, Channel, Message))]
    if opcode == Opcode.FOOTER:
        return None
    return []


def _read_summary(path: Path):
    """The MCAP summary, or None when the file has none (not closed) or it is unreadable."""
    try:
        with open(path, 'rb') as f:
            summary = make_reader(f).get_summary()
    except Exception:  # noqa: BLE001 - any failure means: no usable summary, scan instead
        return None
    if summary is None or not summary.chunk_indexes and summary.statistics is None:
        return None
    return summary


def _has_magic(path: Path) -> bool:
    try:
        with open(path, 'rb') as f:
            return f.read(len(MCAP_MAGIC)) == MCAP_MAGIC
    except OSError:
        return False


def _needs_renaming(type_name: str) -> bool:
    name = type_name.split('/')[-1]
    for suffix in _ACCEPTED_SUFFIXES:
        if name.endswith(suffix):
            name = name[:-len(suffix)]
    return not _VALID_NAME.match(name)


def _rename_type(type_name: str) -> str:
    parts = type_name.split('/')
    return '/'.join(parts[:-1] + [parts[-1].replace('_', '')])


def _rename_types_in_text(text: str) -> str:
    """Rename the rejected type names in ``MSG:`` lines and field types of a definition."""
    def fix(match: re.Match) -> str:
        name = match.group(2)
        return match.group(1) + (_rename_type(name) if _needs_renaming(name) else name)
    text = re.sub(r'^(MSG:\s+)(\S+)', fix, text, flags=re.MULTILINE)
    return re.sub(r'^(\s*)([A-Za-z][A-Za-z0-9_/]*[A-Z][A-Za-z0-9_]*)(?=[\[ \t])', fix, text,
                  flags=re.MULTILINE)


def _parse_field_path(path: str) -> list[str | int]:
    tokens: list[str | int] = []
    for part in path.split('.'):
        m = re.fullmatch(r'([A-Za-z_][A-Za-z0-9_]*)((?:\[\d+\])*)', part)
        if not m:
            raise BagError(f'bad field path {path!r}')
        tokens.append(m.group(1))
        tokens.extend(int(i) for i in re.findall(r'\[(\d+)\]', m.group(2)))
    return tokens


def _resolve(obj: Any, tokens: list[str | int]) -> Any:
    for i, tok in enumerate(tokens):
        if isinstance(tok, int):
            obj = obj[tok]
        elif isinstance(obj, (list, tuple)):
            # A name after a list of messages: map over the list ('knots.time').
            return [_resolve(item, tokens[i:]) for item in obj]
        else:
            obj = getattr(obj, tok)
    return _leaf(obj)


def _leaf(obj: Any) -> Any:
    if hasattr(obj, 'sec') and hasattr(obj, 'nanosec'):
        return obj.sec + obj.nanosec * 1e-9
    if isinstance(obj, (bytes, bytearray)):
        return list(obj)
    if isinstance(obj, (list, tuple)) and obj and hasattr(obj[0], 'sec'):
        return [_leaf(x) for x in obj]
    return obj
