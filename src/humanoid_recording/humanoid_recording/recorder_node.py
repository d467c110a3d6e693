"""Recorder node: every topic of the graph (or a list) to a rosbag2-format MCAP bag.

Subscriptions are ``raw=True``: the callback gets the CDR bytes as they came off the wire and
only puts them, with the receive time, on a queue; a writer thread owns the bag (no
deserialise/serialise round trip, and the executor never waits for the disk).

- Topics: polled from the graph every ``discovery_period_s``, so topics that appear later are
  recorded too; a topic is subscribed once it has a publisher, with a QoS compatible with all
  of them (reliable / transient-local only if every publisher is), depth ``queue_depth``. The
  publishers' profiles are stored as ``offered_qos_profiles``.
- Time: log time = receive time on the node's clock. With ``use_sim_time`` (``start.sh`` sets
  it for every node but the sim) that is sim time from ``/clock``, as rosbag2 does; messages
  received before the first ``/clock`` get log time 0. Publish time = the header stamp for
  types whose first field is a std_msgs/Header, else the log time.
- Safety: the open chunk is closed and handed to the OS every ``flush_period_s`` together with
  a fresh ``metadata.yaml``, so ``kill -9`` loses at most that much; SIGINT/SIGTERM drain the
  queue and close the bag with its summary. An existing bag is never overwritten. Any write
  error (full disk, no permission) is logged once, recording stops and the node exits with
  status 1; the rest of the graph is not affected.

Exit status: 0 after a clean close, 1 on a bag error, 2 on bad parameters.
"""

from __future__ import annotations

import os
import queue
import sys
import threading
import time
from datetime import datetime

import rclpy
import rclpy.exceptions
import rclpy.logging
import rclpy.signals
from rclpy.clock import Clock, ClockType
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node

from humanoid_description.parameters import ParameterSet, Spec

from humanoid_recording import ros_types
from humanoid_recording.bag_writer import (COMPRESSIONS, BagWriteError, BagWriter,
                                           qos_profiles_to_yaml)
from humanoid_recording.message_definitions import DefinitionError

NODE_NAME = 'recorder_node'
_STOP = object()  # queue sentinel: everything before it is written, then the bag is closed


def _hidden(topic: str) -> bool:
    """Whether a topic is hidden (a name component starts with '_', e.g. actions' topics)."""
    return any(part.startswith('_') for part in topic.split('/'))


def parameter_specs():
    """The Spec of every recorder_node parameter (config/recording.yaml holds the values)."""
    fixed = {'read_only': True}
    return {
        'output': Spec("bag folder to create; '' = rosbag2_<date>-<time> in the working "
                       'directory. Never overwritten.', **fixed),
        'topics': Spec('topics to record; empty = every topic of the graph', kind='str[]',
                       **fixed),
        'exclude_topics': Spec('topics never recorded', kind='str[]', **fixed),
        'include_hidden_topics': Spec("also record hidden topics such as actions' "
                                      '/<name>/_action/feedback and status', **fixed),
        'compression': Spec('MCAP chunk compression', choices=tuple(sorted(COMPRESSIONS)),
                            **fixed),
        # 1 GiB: a chunk is held in memory until it is closed.
        'chunk_size': Spec('bytes after which a chunk is closed before the flush', 1, 2 ** 30,
                           **fixed),
        'flush_period_s': Spec('s between chunk flushes (the most a kill -9 loses)', 0.0, 60.0,
                               open_low=True, **fixed),
        'discovery_period_s': Spec('s between polls of the graph for new topics', 0.0, 60.0,
                                   open_low=True, **fixed),
        'queue_depth': Spec('history depth of each subscription', 1, 1000000, **fixed),
        'max_queue_messages': Spec('messages waiting for the writer beyond which new ones '
                                   'are dropped (and counted): bounds memory', 1, 100000000,
                                   **fixed),
        'executor': Spec('events (rclpy EventsExecutor, fast) or single',
                         choices=('events', 'single'), **fixed),
    }


class RecorderNode(Node):
    """Records the graph's topics as raw CDR bytes into a rosbag2 MCAP bag."""

    # name: (default, description)
    def __init__(self, **kwargs) -> None:
        super().__init__(NODE_NAME, **kwargs)
        # config/recording.yaml's values, checked when given; all are read at start only.
        self.params = ParameterSet(self, 'recording.yaml', parameter_specs())
        self.exit_code = 0
        self.stopping = threading.Event()
        self._queue: queue.SimpleQueue = queue.SimpleQueue()
        self._recording = True
        self._dropped = 0
        self._recorded: dict[str, object] = {}
        self._qos_of: dict[str, object] = {}
        self._warned: set[str] = set()
        self._writer = self._open_bag()
        self._writer_thread = threading.Thread(target=self._writer_loop, name='bag_writer',
                                               daemon=True)
        self._writer_thread.start()
        # Wall-clock timer: on sim time a ROS-clock timer would wait for /clock to advance.
        self._discovery_timer = self.create_timer(
            self.param('discovery_period_s'), self._on_discovery_timer,
            clock=Clock(clock_type=ClockType.STEADY_TIME))
        self.get_logger().info(
            f'recording {self._describe_selection()} to {self._writer.bag_dir} '
            f'({self.param("compression")}, flush every {self.param("flush_period_s")} s, '
            f'log time on {"sim" if self._sim_time() else "system"} time)')
        self._on_discovery_timer()

    # -- parameters -----------------------------------------------------------------------

    def param(self, name: str):
        """The value of a parameter (topic lists normalised to absolute names)."""
        value = self.params[name]
        if name in ('topics', 'exclude_topics'):
            return [t if t.startswith('/') else '/' + t for t in ros_types.str_list(value)]
        return value

    # -- set-up -----------------------------------------------------------------------------

    def _open_bag(self) -> BagWriter:
        """Create the bag (raises BagWriteError / BagExistsError: the caller exits)."""
        output = self.param('output') or datetime.now().strftime('rosbag2_%Y_%m_%d-%H_%M_%S')
        return BagWriter(os.path.abspath(os.path.expanduser(output)),
                         compression=self.param('compression'),
                         chunk_size=self.param('chunk_size'),
                         custom_data={'recorder': 'humanoid_recording',
                                      'log_time_clock': 'sim' if self._sim_time() else
                                      'system'})

    def _sim_time(self) -> bool:
        return bool(self.get_parameter('use_sim_time').value)

    def _describe_selection(self) -> str:
        topics = self.param('topics')
        return f'{len(topics)} topics' if topics else 'every topic'

    def _wanted(self, topic: str) -> bool:
        topics = self.param('topics')
        if topic in self.param('exclude_topics'):
            return False
        if topics:
            return topic in topics
        if topic.endswith('/_service_event'):
            # As rosbag2: service introspection only when asked for by name.
            return False
        return self.param('include_hidden_topics') or not _hidden(topic)

    def _warn_once(self, key: str, text: str) -> None:
        if key not in self._warned:
            self._warned.add(key)
            self.get_logger().warning(text)

    # -- callbacks --------------------------------------------------------------------------

    def _on_discovery_timer(self) -> None:
        """Subscribe to new topics of the graph; warn about publishers we cannot match."""
        if not self._recording:
            return
        for topic, types in self.get_topic_names_and_types():
            if topic in self._recorded:
                self._check_new_publishers(topic)
                continue
            if not self._wanted(topic):
                continue
            if len(types) != 1:
                self._warn_once(topic, f'not recording {topic}: it has several types {types}')
                continue
            infos = self.get_publishers_info_by_topic(topic)
            if not infos:
                continue  # wait for a publisher, whose QoS the subscription must match
            self._subscribe(topic, types[0], infos)

    def _subscribe(self, topic: str, type_name: str, infos) -> None:
        try:
            msg_class = ros_types.import_message_class(type_name)
        except (ImportError, DefinitionError) as exc:
            self._warn_once(topic, f'not recording {topic}: {exc}')
            return
        offers = [i.qos_profile for i in infos]
        qos = ros_types.request_qos_for_offers(offers, self.param('queue_depth'))
        offered = qos_profiles_to_yaml([ros_types.qos_to_dict(q) for q in offers])
        type_hash = str(infos[0].topic_type_hash) if infos[0].topic_type_hash else ''
        # The topic is queued before its first message, so the writer knows it in time.
        self._queue.put((None, (topic, type_name, offered, type_hash)))
        put, size, clock = self._queue.put, self._queue.qsize, self.get_clock()
        limit = self.param('max_queue_messages')

        def on_message(data: bytes, topic: str = topic) -> None:
            # Hot path: only the receive time and the bytes; the writer thread does the rest.
            if not self._recording:
                return
            if size() < limit:
                put((topic, clock.now().nanoseconds, data))
            else:
                self._dropped += 1  # memory bound: the writer is hopelessly behind

        self._recorded[topic] = self.create_subscription(msg_class, topic, on_message,
                                                              qos, raw=True)
        self._qos_of[topic] = qos
        self.get_logger().info(f'recording {topic} [{type_name}] '
                               f'({qos_profiles_summary(qos)})')

    def _check_new_publishers(self, topic: str) -> None:
        """Warn once if a publisher appeared that the subscription's QoS cannot match."""
        qos = self._qos_of[topic]
        if qos.reliability != ros_types.ReliabilityPolicy.RELIABLE:
            return
        for info in self.get_publishers_info_by_topic(topic):
            if info.qos_profile.reliability != ros_types.ReliabilityPolicy.RELIABLE:
                self._warn_once(topic + '#qos', f'{topic}: a best-effort publisher '
                                f'({info.node_name}) appeared after subscribing reliably; its '
                                'messages are not recorded')

    def _writer_loop(self) -> None:
        """Writer thread: write until stopped and close the bag; on an error, fail once."""
        stopped = False
        try:
            self._write_until_stopped()
            stopped = True
            self._writer.close()
            return
        except BagWriteError as exc:
            self._fail(exc)
        except Exception as exc:  # noqa: BLE001 - a bug must not end the recording silently
            self._fail(BagWriteError(f'internal error of the bag writer: {exc!r}'))
        self._writer.abort()
        while not stopped and self._queue.get() is not _STOP:
            pass  # drop what is still queued until stop() asks the thread to end

    def _write_until_stopped(self) -> None:
        """Queue items into the bag until the stop sentinel; flush every flush_period_s."""
        period = self.param('flush_period_s')
        next_flush = time.monotonic() + period
        while True:
            try:
                item = self._queue.get(timeout=max(0.0, next_flush - time.monotonic()))
            except queue.Empty:
                item = None
            if item is _STOP:
                return
            if item is not None:
                self._write_item(self._writer, item)
            if item is None or time.monotonic() >= next_flush:
                self._writer.flush()
                next_flush = time.monotonic() + period

    def _write_item(self, writer: BagWriter, item) -> None:
        topic, payload = item[0], item[1:]
        if topic is None:
            name, type_name, offered, type_hash = payload[0]
            try:
                writer.add_topic(name, type_name, offered, type_hash)
            except DefinitionError as exc:
                self.get_logger().warning(f'{name}: recorded without a schema: {exc}')
            return
        writer.write(topic, payload[0], payload[1])

    def _fail(self, exc: BagWriteError) -> None:
        """One error line, recording stops, the node exits with status 1."""
        self._recording = False
        self.exit_code = 1
        self.get_logger().error(f'recording stopped: {exc}; the bag keeps what was flushed '
                                'before the error')
        self.finish()

    # -- shutdown ---------------------------------------------------------------------------

    def finish(self) -> None:
        """Ask the main loop to stop the node (from a signal handler or another thread)."""
        self.stopping.set()

    def stop(self, timeout: float = 20.0) -> int:
        """Stop recording, write what is queued, close the bag; returns the exit status."""
        self._recording = False
        self._discovery_timer.cancel()
        self._queue.put(_STOP)
        self._writer_thread.join(timeout)
        if self._writer_thread.is_alive():
            self.get_logger().error('the bag writer did not finish in time; the bag may lack '
                                    'its summary (bag_reader still reads it)')
            return 1
        if self._dropped:
            self.get_logger().warning(f'{self._dropped} messages were dropped because the '
                                      'writer fell behind')
        if self.exit_code == 0:
            w = self._writer
            counts = ', '.join(f'{t.name} {t.message_count}' for t in w.topics.values())
            self.get_logger().info(f'bag closed: {w.bag_dir}: {w.message_count} messages '
                                   f'on {len(w.topics)} topics ({counts})')
        return self.exit_code


def qos_profiles_summary(qos) -> str:
    """A short text of a subscription QoS for the log."""
    rel = 'reliable' if qos.reliability == ros_types.ReliabilityPolicy.RELIABLE else \
        'best-effort'
    dur = 'transient-local' if qos.durability == ros_types.DurabilityPolicy.TRANSIENT_LOCAL \
        else 'volatile'
    return f'{rel}, {dur}, depth {qos.depth}'


def _make_executor(kind: str):
    if kind == 'events':
        from rclpy.experimental import EventsExecutor
        return EventsExecutor()
    return SingleThreadedExecutor()


def main(args=None) -> int:
    """Console entry: run the recorder until SIGINT/SIGTERM or a bag error."""
    # Signals are handled by run_until_finished (a clean close with the context still up).
    rclpy.init(args=args, signal_handler_options=rclpy.signals.SignalHandlerOptions.NO)
    logger = rclpy.logging.get_logger(NODE_NAME)
    try:
        node = RecorderNode()
    except BagWriteError as exc:
        logger.error(f'not recording: {exc}')
        rclpy.try_shutdown()
        return 1
    except (rclpy.exceptions.ParameterException, ValueError) as exc:
        logger.error(f'not recording: bad parameter: {exc}')
        rclpy.try_shutdown()
        return 2
    executor = _make_executor(node.param('executor'))
    code = ros_types.run_until_finished(node, executor)
    node.destroy_node()
    return code


if __name__ == '__main__':
    sys.exit(main())
