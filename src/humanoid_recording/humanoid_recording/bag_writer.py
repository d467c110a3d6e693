"""rosbag2-format bag writer: a folder with ``metadata.yaml`` and ``<name>_0.mcap`` (no ROS).

The layout is what rosbag2 (Jazzy) writes with its MCAP storage plugin:

- MCAP profile ``ros2``; one schema per type (encoding ``ros2msg``, the full definition text,
  see :mod:`message_definitions`); one channel per topic (message encoding ``cdr``, metadata
  ``offered_qos_profiles`` and ``topic_type_hash``); messages in chunks, compressed per chunk
  (zstd, lz4 or none); at close a ``rosbag2`` metadata record and the summary and indexes.
- ``metadata.yaml``: ``rosbag2_bagfile_information`` version 9.

Data safety: the bag is never written over (an existing non-empty folder, or an existing MCAP
file, is an error). :meth:`BagWriter.flush` ends the open chunk, hands it to the OS and rewrites
``metadata.yaml``; the recorder calls it every ``flush_period_s`` so a killed recorder loses at
most that much. A file that was never closed has no summary; :mod:`bag_reader` reads it by
scanning the chunks. Any error of the file system raises :class:`BagWriteError` once and the
writer then refuses further work.
"""

from __future__ import annotations

import os
import struct
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import IO, Any

import yaml
from mcap.writer import CompressionType, Writer

from humanoid_recording import message_definitions as defs

# libyaml's loader where PyYAML has it (the same documents, parsed in C: a bag's metadata
# holds a QoS string per topic, parsed whenever the bag is opened).
YAML_LOADER = getattr(yaml, 'CSafeLoader', yaml.SafeLoader)

METADATA_FILE = 'metadata.yaml'
METADATA_VERSION = 9
ROS_DISTRO = 'jazzy'
COMPRESSIONS = {'zstd': CompressionType.ZSTD, 'lz4': CompressionType.LZ4,
                'none': CompressionType.NONE}
LIBRARY = 'humanoid_recording/0.1.0 (mcap-python)'

# rmw's "infinite" duration, as rosbag2 writes it for deadline, lifespan and lease duration.
DURATION_INFINITE_NS = 9223372036854775807


class BagWriteError(Exception):
    """The bag cannot be created or written (file system error, full disk, ...)."""


class BagExistsError(BagWriteError):
    """The output already exists; bags are never written over."""


@dataclass
class TopicRecord:
    """A topic of the bag and what is counted for ``metadata.yaml``."""

    name: str
    type: str
    offered_qos_profiles: str
    type_description_hash: str
    channel_id: int
    has_header: bool
    message_count: int = 0


def bag_file_name(bag_dir: Path) -> str:
    """The MCAP file name rosbag2 uses for the first file of a bag folder."""
    return f'{bag_dir.name}_0.mcap'


def header_stamp_ns(data: bytes) -> int | None:
    """The ``header.stamp`` of a CDR message whose first field is a std_msgs/Header.

    After the 4-byte encapsulation header the stamp's ``int32 sec`` and ``uint32 nanosec``
    come first (aligned, so no padding); byte 1 of the encapsulation tells the endianness.
    """
    if len(data) < 12:
        return None
    fmt = '<iI' if data[1] & 1 else '>iI'
    sec, nanosec = struct.unpack_from(fmt, data, 4)
    return sec * 1_000_000_000 + nanosec


def duration_to_dict(ns: int) -> dict[str, int]:
    """A duration in ns as rosbag2's ``{sec, nsec}`` (infinite stays rmw's infinite)."""
    if ns >= DURATION_INFINITE_NS:
        return {'sec': 9223372036, 'nsec': 854775807}
    sec, nsec = divmod(int(ns), 1_000_000_000)
    return {'sec': sec, 'nsec': nsec}


def qos_profiles_to_yaml(profiles: list[dict[str, Any]]) -> str:
    """Serialise QoS profile dicts as rosbag2's ``offered_qos_profiles`` YAML string.

    Each dict has ``history``, ``depth``, ``reliability``, ``durability``, ``deadline``,
    ``lifespan``, ``liveliness``, ``liveliness_lease_duration`` and
    ``avoid_ros_namespace_conventions``; policies are rmw's lower-case names (version 9).
    """
    if not profiles:
        return ''
    return yaml.safe_dump(profiles, default_flow_style=False, sort_keys=False).rstrip('\n')


def qos_profiles_from_yaml(text: str) -> list[dict[str, Any]]:
    """Parse an ``offered_qos_profiles`` string (or list) of a bag into a list of dicts."""
    if not text:
        return []
    items = yaml.load(text, Loader=YAML_LOADER) if isinstance(text, str) else text
    return [dict(item) for item in items or [] if isinstance(item, dict)]


class BagWriter:
    """Writes one rosbag2 bag folder with a single MCAP file.

    Not thread-safe: one thread (the recorder's writer thread) makes all calls.

    :param bag_dir: the bag folder to create; it must not exist or be an empty folder.
    :param compression: ``zstd``, ``lz4`` or ``none`` (per MCAP chunk).
    :param chunk_size: bytes after which a chunk is closed even before the next flush.
    :param definitions: where schemas come from; default: ``AMENT_PREFIX_PATH``.
    :param custom_data: string pairs for ``custom_data`` of ``metadata.yaml``.
    :param open_file: opens the MCAP file (tests inject failing files); default ``open``.
    """

    def __init__(self, bag_dir: str | os.PathLike, *, compression: str = 'zstd',
                 chunk_size: int = 1024 * 1024,
                 definitions: defs.DefinitionLibrary | None = None,
                 custom_data: dict[str, str] | None = None,
                 open_file: Callable[[str, str], IO[bytes]] = open) -> None:
        if compression not in COMPRESSIONS:
            raise ValueError(f'compression must be one of {sorted(COMPRESSIONS)}, '
                             f'not {compression!r}')
        if chunk_size <= 0:
            raise ValueError(f'chunk_size must be > 0, not {chunk_size}')
        self.bag_dir = Path(bag_dir)
        self.mcap_path = self.bag_dir / bag_file_name(self.bag_dir)
        self.metadata_path = self.bag_dir / METADATA_FILE
        self._definitions = definitions or defs.DefinitionLibrary()
        self._custom_data = dict(custom_data or {})
        self._topics: dict[str, TopicRecord] = {}
        self._schemas: dict[str, int] = {}
        self._start_ns: int | None = None
        self._end_ns: int | None = None
        self._count = 0
        self._failed: BaseException | None = None
        self._closed = False
        self._file = self._create(open_file)
        self._guard(self._start, compression, chunk_size)
        self._guard(self.write_metadata)

    # -- public API -----------------------------------------------------------------------

    @property
    def message_count(self) -> int:
        """Messages written so far."""
        return self._count

    @property
    def topics(self) -> dict[str, TopicRecord]:
        """The topics of the bag, by name."""
        return self._topics

    @property
    def failed(self) -> bool:
        """Whether a write error has happened (the writer then refuses more work)."""
        return self._failed is not None

    def add_topic(self, name: str, type_name: str, offered_qos_profiles: str = '',
                  type_description_hash: str = '') -> TopicRecord:
        """Add a topic (a channel) with its type's schema; adding it again is a no-op.

        A type without a definition on disk is recorded without a schema (schema id 0) and
        :class:`message_definitions.DefinitionError` is raised after the channel is added so
        the caller can warn; its messages are still written.
        """
        self._check_usable()
        if name in self._topics:
            return self._topics[name]
        missing: defs.DefinitionError | None = None
        has_header = False
        if type_name not in self._schemas:
            try:
                definition = self._definitions.definition(type_name)
            except defs.DefinitionError as exc:
                missing = exc
                self._schemas[type_name] = 0
            else:
                self._schemas[type_name] = self._guard(
                    self._writer.register_schema, type_name, definition.encoding,
                    definition.text.encode('utf-8'))
        if self._schemas[type_name]:
            has_header = self._definitions.definition(type_name).has_header
        if not type_description_hash:
            type_description_hash = self._definitions.type_hash(type_name)
        channel_id = self._guard(
            self._writer.register_channel, name, 'cdr', self._schemas[type_name],
            {'offered_qos_profiles': offered_qos_profiles,
             'topic_type_hash': type_description_hash})
        record = TopicRecord(name, type_name, offered_qos_profiles, type_description_hash,
                             channel_id, has_header)
        self._topics[name] = record
        if missing is not None:
            raise missing
        return record

    def write(self, topic: str, log_time_ns: int, data: bytes,
              publish_time_ns: int | None = None, sequence: int = 0) -> None:
        """Write one serialized message of a topic added before.

        :param publish_time_ns: default: the header stamp for types that start with a
            std_msgs/Header, else the log time.
        """
        self._check_usable()
        record = self._topics[topic]
        if publish_time_ns is None:
            stamp = header_stamp_ns(data) if record.has_header else None
            publish_time_ns = stamp if stamp is not None and stamp >= 0 else log_time_ns
        log_time_ns = max(0, int(log_time_ns))
        self._guard(self._writer.add_message, record.channel_id, log_time_ns, data,
                    int(publish_time_ns), sequence)
        record.message_count += 1
        self._count += 1
        if self._start_ns is None or log_time_ns < self._start_ns:
            self._start_ns = log_time_ns
        if self._end_ns is None or log_time_ns > self._end_ns:
            self._end_ns = log_time_ns

    def flush(self) -> None:
        """End the open chunk, hand all bytes to the OS and rewrite ``metadata.yaml``."""
        self._check_usable()
        self._guard(self._writer.flush)
        self._guard(self.write_metadata)

    def close(self) -> None:
        """Write the summary and indexes, close the file and write the final metadata."""
        if self._closed:
            return
        self._check_usable()
        self._guard(self._writer.add_metadata, 'rosbag2', {
            'serialized_metadata': yaml.safe_dump(self.metadata()['rosbag2_bagfile_information'],
                                                  default_flow_style=False, sort_keys=False)})
        self._guard(self._writer.finish)
        self._guard(self._file.close)
        self._closed = True
        self._guard(self.write_metadata)

    def abort(self) -> None:
        """Close the file without a summary (after an error); never raises."""
        self._closed = True
        try:
            self._file.close()
        except Exception:  # noqa: BLE001 - the file is being given up
            pass

    def metadata(self) -> dict[str, Any]:
        """The ``metadata.yaml`` content for what has been written so far."""
        start = self._start_ns or 0
        duration = (self._end_ns - start) if self._end_ns is not None else 0
        return {'rosbag2_bagfile_information': {
            'version': METADATA_VERSION,
            'storage_identifier': 'mcap',
            'duration': {'nanoseconds': duration},
            'starting_time': {'nanoseconds_since_epoch': start},
            'message_count': self._count,
            'topics_with_message_count': [
                {'topic_metadata': {
                    'name': t.name,
                    'type': t.type,
                    'serialization_format': 'cdr',
                    'offered_qos_profiles': t.offered_qos_profiles,
                    'type_description_hash': t.type_description_hash},
                 'message_count': t.message_count}
                for t in self._topics.values()],
            # Chunk compression is internal to the MCAP storage: rosbag2 leaves these empty
            # (a value here would mean file or message compression to `ros2 bag`).
            'compression_format': '',
            'compression_mode': '',
            'relative_file_paths': [self.mcap_path.name],
            'files': [{'path': self.mcap_path.name,
                       'starting_time': {'nanoseconds_since_epoch': start},
                       'duration': {'nanoseconds': duration},
                       'message_count': self._count}],
            'custom_data': self._custom_data or None,
            'ros_distro': ROS_DISTRO,
        }}

    def write_metadata(self) -> None:
        """Write ``metadata.yaml`` atomically (a temporary file renamed over the old one)."""
        tmp = self.metadata_path.with_name(METADATA_FILE + '.tmp')
        with open(tmp, 'w', encoding='utf-8') as f:
            yaml.safe_dump(self.metadata(), f, default_flow_style=False, sort_keys=False)
            f.flush()
        os.replace(tmp, self.metadata_path)

    # -- internals ------------------------------------------------------------------------

    def _create(self, open_file: Callable[[str, str], IO[bytes]]) -> IO[bytes]:
        """Create the bag folder and the MCAP file, refusing anything that exists."""
        d = self.bag_dir
        if d.exists() and (not d.is_dir() or any(d.iterdir())):
            raise BagExistsError(f'bag output {d} already exists; choose a new name '
                                 '(bags are never written over)')
        try:
            d.mkdir(parents=True, exist_ok=True)
            # 'x': fails if the file appeared meanwhile, so nothing is ever truncated.
            return open_file(str(self.mcap_path), 'xb')
        except FileExistsError as exc:
            raise BagExistsError(f'bag file {self.mcap_path} already exists') from exc
        except OSError as exc:
            raise BagWriteError(f'cannot create bag {d}: {exc.strerror or exc}') from exc

    def _start(self, compression: str, chunk_size: int) -> None:
        self._writer = Writer(self._file, chunk_size=chunk_size,
                              compression=COMPRESSIONS[compression])
        self._writer.start(profile='ros2', library=LIBRARY)
        self._file.flush()

    def _check_usable(self) -> None:
        if self._failed is not None:
            raise BagWriteError(f'bag {self.bag_dir} is unusable after an earlier error: '
                                f'{self._failed}')
        if self._closed:
            raise BagWriteError(f'bag {self.bag_dir} is closed')

    def _guard(self, fn: Callable[..., Any], *args: Any) -> Any:
        """Run a file operation; an OS error marks the writer failed and becomes one error."""
        try:
            return fn(*args)
        except OSError as exc:
            self._failed = exc
            raise BagWriteError(f'writing bag {self.bag_dir} failed: '
                                f'{exc.strerror or exc}'
                                f'{" (" + exc.filename + ")" if exc.filename else ""}') from exc
