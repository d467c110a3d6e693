"""The ROS-side helpers the recorder and the player share: message classes, QoS, main loop.

No rosidl_runtime_py here (it is not on PyPI): message classes are imported by name, and QoS
profiles are converted to and from the dicts rosbag2 stores in ``offered_qos_profiles``.
"""

from __future__ import annotations

import importlib
import signal
from typing import Any

import rclpy

from rclpy.duration import Duration
from rclpy.executors import ExternalShutdownException
from rclpy.qos import (DurabilityPolicy, HistoryPolicy, LivelinessPolicy, QoSProfile,
                       ReliabilityPolicy)
from rclpy.task import Future

from humanoid_recording.bag_writer import DURATION_INFINITE_NS, duration_to_dict
from humanoid_recording.message_definitions import split_type_name

# rmw's names of the policies (rmw_qos_*_policy_to_str), as rosbag2 writes them (version 9).
_HISTORY = {HistoryPolicy.SYSTEM_DEFAULT: 'system_default', HistoryPolicy.KEEP_LAST: 'keep_last',
            HistoryPolicy.KEEP_ALL: 'keep_all', HistoryPolicy.UNKNOWN: 'unknown'}
_RELIABILITY = {ReliabilityPolicy.SYSTEM_DEFAULT: 'system_default',
                ReliabilityPolicy.RELIABLE: 'reliable',
                ReliabilityPolicy.BEST_EFFORT: 'best_effort',
                ReliabilityPolicy.UNKNOWN: 'unknown'}
_DURABILITY = {DurabilityPolicy.SYSTEM_DEFAULT: 'system_default',
               DurabilityPolicy.TRANSIENT_LOCAL: 'transient_local',
               DurabilityPolicy.VOLATILE: 'volatile', DurabilityPolicy.UNKNOWN: 'unknown'}
_LIVELINESS = {LivelinessPolicy.SYSTEM_DEFAULT: 'system_default',
               LivelinessPolicy.AUTOMATIC: 'automatic',
               LivelinessPolicy.MANUAL_BY_TOPIC: 'manual_by_topic',
               LivelinessPolicy.UNKNOWN: 'unknown'}
for _enum, _names in ((ReliabilityPolicy, _RELIABILITY), (DurabilityPolicy, _DURABILITY),
                      (LivelinessPolicy, _LIVELINESS)):
    if hasattr(_enum, 'BEST_AVAILABLE'):
        _names[_enum.BEST_AVAILABLE] = 'best_available'


def import_message_class(type_name: str) -> type:
    """The Python class of a ROS type name, including rosidl's generated action/service parts.

    ``pkg/msg/Name``; ``pkg/action/A_FeedbackMessage`` -> ``A.Impl.FeedbackMessage``;
    ``pkg/action/A_Goal`` -> ``A.Goal``; ``pkg/srv/S_Request`` -> ``S.Request``; ...

    :raises ImportError: when the package or the type is not installed.
    """
    pkg, ns, name = split_type_name(type_name)
    module = importlib.import_module(f'{pkg}.{ns}')
    if hasattr(module, name):
        return getattr(module, name)
    base, _, part = name.partition('_')
    owner = getattr(module, base, None)
    if owner is not None and part:
        impl = getattr(owner, 'Impl', None)
        candidates = [(owner, part)]
        if impl is not None:
            candidates.append((impl, part))
            first, _, rest = part.partition('_')
            # A_SendGoal_Request -> A.Impl.SendGoalService.Request
            candidates.append((getattr(impl, first + 'Service', None), rest))
            if part == 'GoalStatusMessage':
                candidates.append((impl, 'GoalStatusMessage'))
        for holder, attr in candidates:
            if holder is not None and attr and hasattr(holder, attr):
                return getattr(holder, attr)
    raise ImportError(f'message type {type_name} is not importable from {pkg}.{ns}')


def _ns(duration: Duration) -> int:
    return int(duration.nanoseconds)


def qos_to_dict(qos: QoSProfile) -> dict[str, Any]:
    """A QoS profile as rosbag2's dict (policy names lower case, durations ``{sec, nsec}``)."""
    return {
        'history': _HISTORY.get(qos.history, 'unknown'),
        'depth': int(qos.depth),
        'reliability': _RELIABILITY.get(qos.reliability, 'unknown'),
        'durability': _DURABILITY.get(qos.durability, 'unknown'),
        'deadline': duration_to_dict(_ns(qos.deadline)),
        'lifespan': duration_to_dict(_ns(qos.lifespan)),
        'liveliness': _LIVELINESS.get(qos.liveliness, 'unknown'),
        'liveliness_lease_duration': duration_to_dict(_ns(qos.liveliness_lease_duration)),
        'avoid_ros_namespace_conventions': bool(qos.avoid_ros_namespace_conventions),
    }


def _policy(names: dict, value: Any, default: Any) -> Any:
    if isinstance(value, int):
        for policy in names:
            if int(policy) == value:
                return policy
        return default
    for policy, name in names.items():
        if name == str(value).lower():
            return policy
    return default


def _duration(value: Any) -> Duration | None:
    if not isinstance(value, dict):
        return None
    ns = int(value.get('sec', 0)) * 1_000_000_000 + int(value.get('nsec', 0))
    if ns >= DURATION_INFINITE_NS or ns <= 0:
        return None  # infinite / unset: keep rclpy's default
    return Duration(nanoseconds=ns)


def request_qos_for_offers(offers: list[QoSProfile], depth: int) -> QoSProfile:
    """The subscription QoS that connects to every publisher and keeps what they offer.

    As rosbag2: reliable only if every publisher is reliable (a reliable subscription cannot
    match a best-effort publisher), transient-local only if every publisher is (to get their
    latched messages); keep-last ``depth`` so a burst waits in the queue instead of being lost.
    """
    reliable = bool(offers) and all(q.reliability == ReliabilityPolicy.RELIABLE for q in offers)
    latched = bool(offers) and all(q.durability == DurabilityPolicy.TRANSIENT_LOCAL
                                   for q in offers)
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST, depth=depth,
        reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE)


def offer_qos_for_recorded(profiles: list[dict[str, Any]], depth: int) -> QoSProfile:
    """The publisher QoS for replaying a topic, from the profiles recorded for it.

    The first recorded profile's reliability, durability, deadline, liveliness and lease
    duration (as rosbag2's player, which uses them when all publishers agree); history is
    keep-last ``depth`` (the recorded depth is often unknown). Unknown values: reliable,
    volatile.
    """
    qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=depth,
                     reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.VOLATILE)
    if not profiles:
        return qos
    first = profiles[0]
    if any(p.get('reliability') != first.get('reliability') or
           p.get('durability') != first.get('durability') for p in profiles[1:]):
        return qos  # publishers disagreed: rosbag2 falls back to its default offer
    qos.reliability = _policy(_RELIABILITY, first.get('reliability'), qos.reliability)
    if qos.reliability in (ReliabilityPolicy.UNKNOWN, ReliabilityPolicy.SYSTEM_DEFAULT):
        qos.reliability = ReliabilityPolicy.RELIABLE
    qos.durability = _policy(_DURABILITY, first.get('durability'), qos.durability)
    if qos.durability in (DurabilityPolicy.UNKNOWN, DurabilityPolicy.SYSTEM_DEFAULT):
        qos.durability = DurabilityPolicy.VOLATILE
    liveliness = _policy(_LIVELINESS, first.get('liveliness'), None)
    if liveliness in (LivelinessPolicy.AUTOMATIC, LivelinessPolicy.MANUAL_BY_TOPIC):
        qos.liveliness = liveliness
    for key in ('deadline', 'liveliness_lease_duration'):
        value = _duration(first.get(key))
        if value is not None:
            setattr(qos, key, value)
    return qos


def str_list(value) -> list[str] | None:
    """A string-list parameter value ([] and unset are the empty list); None if invalid."""
    if value is None:
        return []
    if isinstance(value, (list, tuple)) and all(isinstance(v, str) for v in value):
        return [v for v in value if v]
    if isinstance(value, (list, tuple, bytes)) and len(value) == 0:
        return []
    return None


def run_until_finished(node, executor) -> int:
    """Spin ``node`` until SIGINT/SIGTERM or ``node.finish()``, then ``node.stop()``.

    The signals only set a flag (the nodes' main() turns rclpy's handlers off), so the context
    is still valid while the node stops and its last log lines reach /rosout. The spin is cut
    into 0.1 s slices so the flag is seen soon; slices use spin_until_future_complete because
    rclpy 7.1's EventsExecutor.spin() does not dispatch anything here.
    """
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: node.finish())
    executor.add_node(node)
    never = Future()  # never completed: the slices just time out
    try:
        while rclpy.ok(context=node.context) and not node.stopping.is_set():
            executor.spin_until_future_complete(never, timeout_sec=0.1)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        code = node.stop()
        executor.remove_node(node)
        rclpy.try_shutdown()
    return code
