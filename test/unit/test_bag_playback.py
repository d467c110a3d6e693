"""Replay timing and the ROS-side helpers (message classes, QoS), without a running graph."""
import pytest
from action_msgs.msg import GoalStatusArray
from humanoid_msgs.action import ExecuteMotion
from humanoid_msgs.msg import MotionPlan
from humanoid_msgs.srv import PlanMotion
from rclpy.duration import Duration
from rclpy.qos import (DurabilityPolicy, HistoryPolicy, LivelinessPolicy, QoSProfile,
                       ReliabilityPolicy)

from humanoid_recording import ros_types
from humanoid_recording.bag_writer import (duration_to_dict, qos_profiles_from_yaml,
                                           qos_profiles_to_yaml)
from humanoid_recording.playback import PlaybackClock


class FakeClock:
    def __init__(self):
        self.t = 100.0

    def __call__(self):
        return self.t


def test_playback_clock_maps_bag_time_to_wall_time_with_rate():
    now = FakeClock()
    c = PlaybackClock(5_000_000_000, rate=2.0, now=now)
    assert c.wall_for(5_000_000_000) == pytest.approx(100.0)
    assert c.wall_for(7_000_000_000) == pytest.approx(101.0)  # 2 s of bag in 1 s
    now.t = 100.5
    assert c.bag_at() == 6_000_000_000


def test_rate_change_reanchors_without_a_jump():
    now = FakeClock()
    c = PlaybackClock(0, rate=1.0, now=now)
    now.t = 101.0
    c.set_rate(0.5)
    assert c.bag_at() == 1_000_000_000  # no jump at the change
    assert c.wall_for(2_000_000_000) == pytest.approx(103.0)  # then half speed
    with pytest.raises(ValueError):
        c.set_rate(0.0)
    with pytest.raises(ValueError):
        PlaybackClock(0, rate=-1.0)


def test_message_classes_by_type_name_including_generated_action_parts():
    imp = ros_types.import_message_class
    assert imp('humanoid_msgs/msg/MotionPlan') is MotionPlan
    assert imp('humanoid_msgs/MotionPlan') is MotionPlan
    assert imp('action_msgs/msg/GoalStatusArray') is GoalStatusArray
    assert imp('humanoid_msgs/action/ExecuteMotion_FeedbackMessage') is \
        ExecuteMotion.Impl.FeedbackMessage
    assert imp('humanoid_msgs/action/ExecuteMotion_Goal') is ExecuteMotion.Goal
    assert imp('humanoid_msgs/action/ExecuteMotion_SendGoal_Request') is \
        ExecuteMotion.Impl.SendGoalService.Request
    assert imp('humanoid_msgs/srv/PlanMotion_Response') is PlanMotion.Response
    with pytest.raises(ImportError):
        imp('humanoid_msgs/msg/NoSuchType')
    with pytest.raises(ImportError):
        imp('no_such_pkg/msg/Thing')


def test_qos_dict_round_trip_as_rosbag2_writes_it():
    qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=50,
                     reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL,
                     deadline=Duration(seconds=0.5),
                     liveliness=LivelinessPolicy.AUTOMATIC)
    d = ros_types.qos_to_dict(qos)
    assert d['history'] == 'keep_last' and d['reliability'] == 'reliable'
    assert d['durability'] == 'transient_local' and d['liveliness'] == 'automatic'
    assert d['deadline'] == {'sec': 0, 'nsec': 500_000_000}
    assert d['lifespan'] == {'sec': 0, 'nsec': 0}  # rmw's "default"
    assert duration_to_dict(2**63 - 1) == {'sec': 9223372036, 'nsec': 854775807}  # infinite
    assert qos_profiles_from_yaml(qos_profiles_to_yaml([d])) == [d]
    offer = ros_types.offer_qos_for_recorded([d], depth=1000)
    assert offer.reliability == ReliabilityPolicy.RELIABLE
    assert offer.durability == DurabilityPolicy.TRANSIENT_LOCAL
    assert offer.deadline == Duration(seconds=0.5) and offer.depth == 1000


def test_offered_qos_for_unknown_or_mixed_recordings_is_the_default():
    default = ros_types.offer_qos_for_recorded([], depth=10)
    assert default.reliability == ReliabilityPolicy.RELIABLE
    assert default.durability == DurabilityPolicy.VOLATILE
    a = {'reliability': 'best_effort', 'durability': 'volatile'}
    b = {'reliability': 'reliable', 'durability': 'volatile'}
    assert ros_types.offer_qos_for_recorded([a], 10).reliability == \
        ReliabilityPolicy.BEST_EFFORT
    assert ros_types.offer_qos_for_recorded([a, b], 10).reliability == \
        ReliabilityPolicy.RELIABLE
    legacy = {'reliability': 1, 'durability': 1, 'history': 3}  # rosbag2 < v9: integers
    assert ros_types.offer_qos_for_recorded([legacy], 10).durability == \
        DurabilityPolicy.TRANSIENT_LOCAL


def test_subscription_qos_matches_every_publisher():
    reliable = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                          durability=DurabilityPolicy.TRANSIENT_LOCAL)
    best = QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT,
                      durability=DurabilityPolicy.VOLATILE)
    q = ros_types.request_qos_for_offers([reliable], depth=1000)
    assert (q.reliability, q.durability, q.depth) == (
        ReliabilityPolicy.RELIABLE, DurabilityPolicy.TRANSIENT_LOCAL, 1000)
    q = ros_types.request_qos_for_offers([reliable, best], depth=1000)
    assert (q.reliability, q.durability) == (ReliabilityPolicy.BEST_EFFORT,
                                             DurabilityPolicy.VOLATILE)
