"""Player node: replays a rosbag2 MCAP bag with its recorded timing.

The recorded CDR bytes are published as they are (``publisher.publish(bytes)``), in log-time
order, each at ``start + (log_time - first) / rate`` of wall time; ``start_offset`` skips the
first seconds of the bag, ``topics`` selects topics, ``loop`` plays it again and again. Each
topic is offered with the QoS it was recorded with (reliability, durability, deadline and
liveliness of the recorded publishers; keep-last ``queue_depth``), so latched topics such as
``/motion_plan`` are latched again. Types come from the bag; the Python class is needed only
to create the publisher.

``publish_clock`` publishes rosgraph_msgs/Clock on ``/clock`` at ``clock_hz`` from the bag's
log times (what ``ros2 bag play --clock`` does); the bag's own ``/clock`` topic is then not
replayed. Without it a recorded ``/clock`` is replayed like any topic (for a bag recorded on
system time that reproduces the sim's clock).

Exit status: 0 when done, 1 when the bag cannot be read, 2 on bad parameters.
"""

from __future__ import annotations

import sys
import threading
import time

import rclpy
import rclpy.exceptions
import rclpy.logging
import rclpy.signals
from rclpy.duration import Duration
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock

from humanoid_description import graph
from humanoid_description.parameters import ParameterSet, Spec

from humanoid_recording import ros_types
from humanoid_recording.bag_reader import Bag, BagError
from humanoid_recording.playback import PlaybackClock

NODE_NAME = 'player_node'
CLOCK_TOPIC = graph.CLOCK


def clock_qos() -> QoSProfile:
    """QoS of the generated /clock: reliable keep-last 10, as the sim publishes it."""
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10,
                      reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.VOLATILE)


def parameter_specs():
    """The Spec of every player_node parameter (config/recording.yaml holds the values)."""
    fixed = {'read_only': True}
    return {
        'bag': Spec('bag folder (or .mcap file) to play', **fixed),
        # 1000x: a 10 s bag in 10 ms of wall time, already faster than DDS delivers.
        'rate': Spec('playback speed factor; may be changed while playing', 0.0, 1000.0,
                     open_low=True),
        'start_offset': Spec('s of the bag skipped at the start', 0.0, 1.0e6, **fixed),
        'topics': Spec('topics to play; empty = all', kind='str[]', **fixed),
        'loop': Spec('play again from the start offset when done', **fixed),
        'publish_clock': Spec('publish /clock from the log times (the bag /clock topic is '
                              'then not played)', **fixed),
        'clock_hz': Spec('rate of the generated /clock (wall time)', 0.0, 1000.0,
                         open_low=True, **fixed),
        'start_delay_s': Spec('s of wall time before the first message (discovery)', 0.0,
                              600.0, **fixed),
        'wait_for_subscribers_s': Spec('at most this long after the delay, wait until every '
                                       'publisher has a subscriber', 0.0, 600.0, **fixed),
        'queue_depth': Spec('history depth of each publisher', 1, 1000000, **fixed),
        'exit_when_done': Spec('exit after the last message (when not looping)', **fixed),
    }


def _check_bag(values):
    if not values['bag']:
        raise ValueError('bag must be a path (bag:=<folder or .mcap file>)')
    return None


class PlayerNode(Node):
    """Publishes the messages of a bag with the recorded timing."""

    def __init__(self, **kwargs) -> None:
        super().__init__(NODE_NAME, **kwargs)
        self._playback: PlaybackClock | None = None  # the on-set check below may look at it
        # config/recording.yaml's values, checked when given; only the rate may change.
        self.params = ParameterSet(self, 'recording.yaml', parameter_specs(),
                                   derive=_check_bag, apply=self._apply_parameters)
        self.exit_code = 0
        self.stopping = threading.Event()
        self.played = 0
        self._stop = threading.Event()
        self._bag = self._open_bag()
        self._publishers_by_topic = self._create_publishers()
        self._clock_pub = (self.create_publisher(Clock, CLOCK_TOPIC, clock_qos())
                           if self.param('publish_clock') else None)
        self._thread = threading.Thread(target=self._playback_loop, name='playback',
                                        daemon=True)
        self._thread.start()

    # -- parameters -------------------------------------------------------------------------

    def param(self, name: str):
        """The value of a parameter (string lists normalised)."""
        value = self.params[name]
        return ros_types.str_list(value) if name == 'topics' else value

    def _apply_parameters(self, derived, values, changed) -> None:
        """A new ``rate`` takes effect at once (the others are read-only)."""
        if 'rate' in changed and self._playback is not None:
            self._playback.set_rate(float(values['rate']))
            self.get_logger().info(f'rate {values["rate"]}')

    # -- set-up -----------------------------------------------------------------------------

    def _open_bag(self) -> Bag:
        bag = Bag(self.param('bag'))
        if bag.recovered:
            self.get_logger().warning(f'{bag.path} was not closed (recorder killed?): '
                                      'playing what its chunks hold')
        return bag

    def _selected_topics(self) -> list[str]:
        wanted = self.param('topics') or list(self._bag.topics)
        missing = [t for t in wanted if t not in self._bag.topics]
        if missing:
            raise BagError(f'{self._bag.path} has no topic {missing} '
                           f'(it has {sorted(self._bag.topics)})')
        if self.param('publish_clock') and CLOCK_TOPIC in wanted:
            wanted.remove(CLOCK_TOPIC)
            self.get_logger().info('publish_clock: the bag /clock topic is not played')
        return wanted

    def _create_publishers(self) -> dict[str, object]:
        publishers = {}
        depth = self.param('queue_depth')
        for topic in self._selected_topics():
            info = self._bag.topics[topic]
            try:
                msg_class = ros_types.import_message_class(info.type)
            except (ImportError, ValueError) as exc:
                self.get_logger().warning(f'not playing {topic}: {exc}')
                continue
            qos = ros_types.offer_qos_for_recorded(info.offered_qos_profiles, depth)
            publishers[topic] = self.create_publisher(msg_class, topic, qos)
        return publishers

    # -- playback (its own thread; rclpy publishers are thread-safe) ----------------------

    def _playback_loop(self) -> None:
        """Wait for discovery, then play once or in a loop; then ``finish()`` the node."""
        try:
            if self._stop.wait(self.param('start_delay_s')):
                return
            self._wait_for_subscribers(self.param('wait_for_subscribers_s'))
            while not self._stop.is_set():
                start = time.monotonic()
                count = self._play_once()
                self.played += count
                self.get_logger().info(f'played {count} messages of {self._bag.path} in '
                                       f'{time.monotonic() - start:.2f} s')
                if not self.param('loop') or count == 0:
                    break
            self._wait_for_acks(2.0)
        except Exception as exc:  # noqa: BLE001 - report and end instead of a dead thread
            self.exit_code = 1
            self.get_logger().error(f'playback failed: {exc}')
        finally:
            if self.param('exit_when_done') or self.exit_code:
                self.finish()

    def _wait_for_acks(self, timeout: float) -> None:
        """Give reliable subscribers the time to acknowledge the last messages before exit."""
        end = time.monotonic() + timeout
        for pub in self._publishers_by_topic.values():
            left = max(0.0, end - time.monotonic())
            pub.wait_for_all_acked(Duration(nanoseconds=int(left * 1e9)))

    def _wait_for_subscribers(self, timeout: float) -> None:
        end = time.monotonic() + timeout
        while time.monotonic() < end and not self._stop.is_set():
            if all(p.get_subscription_count() > 0 for p in self._publishers_by_topic.values()):
                return
            time.sleep(0.05)

    def _play_once(self) -> int:
        """Publish the selected messages once, on time; returns how many were published."""
        first, _ = self._bag.time_range_ns()
        start_ns = first + int(round(self.param('start_offset') * 1e9))
        clock = self._playback = PlaybackClock(start_ns, self.param('rate'))
        period = 1.0 / self.param('clock_hz')
        next_tick = time.monotonic()
        count = 0
        for msg in self._bag.messages(topics=list(self._publishers_by_topic),
                                      start_ns=start_ns):
            due = clock.wall_for(msg.log_time_ns)
            while True:
                now = time.monotonic()
                if self._clock_pub is not None and next_tick <= now:
                    self._publish_clock(clock.bag_at(now))
                    next_tick += period
                    if next_tick < now:  # fell behind: no burst of stale ticks
                        next_tick = now + period
                    continue
                if due <= now:
                    break
                wake = min(due, next_tick) if self._clock_pub is not None else due
                # Rate changes re-anchor the clock: never sleep long on a stale due time.
                if self._stop.wait(min(wake - now, 0.05)):
                    return count
                due = clock.wall_for(msg.log_time_ns)
            self._publishers_by_topic[msg.topic].publish(msg.data)
            count += 1
        return count

    def _publish_clock(self, bag_ns: int) -> None:
        stamp = Clock()
        stamp.clock.sec, stamp.clock.nanosec = divmod(max(0, bag_ns), 1_000_000_000)
        self._clock_pub.publish(stamp)

    # -- shutdown ---------------------------------------------------------------------------

    def finish(self) -> None:
        """Ask the main loop to stop the node (from a signal handler or another thread)."""
        self.stopping.set()

    def stop(self) -> int:
        """Stop playback; returns the exit status."""
        self._stop.set()
        self._thread.join(5.0)
        return self.exit_code


def main(args=None) -> int:
    """Console entry: play the bag, exit when done (or on SIGINT/SIGTERM)."""
    # Signals are handled by run_until_finished (the context stays up until the node stops).
    rclpy.init(args=args, signal_handler_options=rclpy.signals.SignalHandlerOptions.NO)
    logger = rclpy.logging.get_logger(NODE_NAME)
    try:
        node = PlayerNode()
    except BagError as exc:
        logger.error(f'not playing: {exc}')
        rclpy.try_shutdown()
        return 1
    except (rclpy.exceptions.ParameterException, ValueError) as exc:
        logger.error(f'not playing: bad parameter: {exc}')
        rclpy.try_shutdown()
        return 2
    from rclpy.experimental import EventsExecutor
    code = ros_types.run_until_finished(node, EventsExecutor())
    node.destroy_node()
    return code

if __name__ == '__main__':
    sys.exit(main())
