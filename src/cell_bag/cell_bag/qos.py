"""QoS profiles as rosbag2 writes them in ``offered_qos_profiles`` (YAML), and back."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from cell_bag.layout import INFINITE_DURATION

if TYPE_CHECKING:
    from rclpy.qos import QoSProfile


def _duration(nanoseconds: int) -> dict[str, int]:
    """A QoS duration; 0 (RMW's "unspecified", which DDS offers as infinite) is written as infinite,
    as the offered QoS of a publisher's endpoint info says."""
    if nanoseconds >= 9223372036854775807 or nanoseconds <= 0:
        return dict(INFINITE_DURATION)
    return {'sec': nanoseconds // 1_000_000_000, 'nsec': nanoseconds % 1_000_000_000}


def qos_to_dict(qos: Any) -> dict[str, Any]:
    """An rclpy QoSProfile as a version 9 ``offered_qos_profiles`` entry."""
    return {
        'history': qos.history.name.lower(), 'depth': int(qos.depth),
        'reliability': qos.reliability.name.lower(), 'durability': qos.durability.name.lower(),
        'deadline': _duration(qos.deadline.nanoseconds), 'lifespan': _duration(qos.lifespan.nanoseconds),
        'liveliness': qos.liveliness.name.lower(),
        'liveliness_lease_duration': _duration(qos.liveliness_lease_duration.nanoseconds),
        'avoid_ros_namespace_conventions': bool(qos.avoid_ros_namespace_conventions),
    }


def qos_from_dict(entries: list[dict[str, Any]]) -> QoSProfile:
    """The QoS to publish a recorded topic with: what its publishers offered."""
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy  # noqa: PLC0415 (the library runs without rclpy)

    entry = entries[0] if entries else {}
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST, depth=max(int(entry.get('depth', 10) or 10), 1),
        reliability=ReliabilityPolicy.BEST_EFFORT if entry.get('reliability') == 'best_effort'
        else ReliabilityPolicy.RELIABLE,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if entry.get('durability') == 'transient_local'
        else DurabilityPolicy.VOLATILE)


def matching_qos(offered: list[Any], depth: int) -> QoSProfile:
    """A subscription's QoS that matches every publisher's offered one: reliable only if they all
    offer reliable, transient-local only if they all do (none offered yet: reliable, volatile)."""
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy  # noqa: PLC0415 (as above)

    return QoSProfile(
        depth=depth,
        reliability=ReliabilityPolicy.RELIABLE if all(q.reliability == ReliabilityPolicy.RELIABLE for q in offered)
        else ReliabilityPolicy.BEST_EFFORT,
        durability=DurabilityPolicy.TRANSIENT_LOCAL
        if offered and all(q.durability == DurabilityPolicy.TRANSIENT_LOCAL for q in offered)
        else DurabilityPolicy.VOLATILE)
