"""What a topic's discovered publishers offer, in the terms a bag and a matching reader need.

rosbag2 records, per topic, every publisher's offered QoS (string enums, ``{sec, nsec}``
durations) and the type's RIHS01 hash; a recorder that subscribes to a topic found in the graph
asks for what all its publishers give, so that it matches each one: reliable only if every
publisher is, transient-local only if every publisher is.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rclpy.topic_endpoint_info import TopicEndpointInfo

from force_control_bags.format import qos_profile
from force_control_bags.recording import Offered


def _duration(value: Any) -> dict[str, int]:
    nanoseconds = int(value.nanoseconds)
    return {'sec': nanoseconds // 1_000_000_000, 'nsec': nanoseconds % 1_000_000_000}


def offered_qos(profile: QoSProfile) -> dict[str, Any]:
    """A discovered publisher's QoS in rosbag2's metadata form."""
    return qos_profile(
        history=profile.history.name.lower(),
        depth=int(profile.depth),
        reliability=profile.reliability.name.lower(),
        durability=profile.durability.name.lower(),
        deadline=_duration(profile.deadline),
        lifespan=_duration(profile.lifespan),
        liveliness=profile.liveliness.name.lower(),
        liveliness_lease_duration=_duration(profile.liveliness_lease_duration),
        avoid_ros_namespace_conventions=bool(profile.avoid_ros_namespace_conventions),
    )


def offered(publishers: Sequence[TopicEndpointInfo]) -> Offered:
    """The ``publishers``' QoS profiles and their RIHS01 type hash ('' unless exactly one)."""
    hashes = {h for h in (str(i.topic_type_hash) for i in publishers) if h.startswith('RIHS01_')}
    return [offered_qos(i.qos_profile) for i in publishers], hashes.pop() if len(hashes) == 1 else ''


def reader_qos(publishers: Sequence[TopicEndpointInfo], depth: int) -> QoSProfile:
    """A keep-last ``depth`` reader QoS that matches every one of ``publishers``."""
    reliable = all(p.qos_profile.reliability == ReliabilityPolicy.RELIABLE for p in publishers)
    latched = all(p.qos_profile.durability == DurabilityPolicy.TRANSIENT_LOCAL for p in publishers)
    return QoSProfile(
        depth=depth,
        reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE,
    )
