"""Bag playback for ``force_bag play``: republish the recorded CDR bytes with their timing and QoS.

Messages go out in log-time order, each at its recorded offset from the first (divided by
``rate``), on a publisher with the QoS its recording publisher offered. ``clock_hz``
publishes /clock with the bag's time, so nodes under use_sim_time follow the replay.
"""

from __future__ import annotations

import heapq
import time
from collections.abc import Mapping
from typing import Any

import rclpy
from rclpy.duration import Duration
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock

from force_control.protocol import MATCH_SETTLE_S
from force_control.ros.matching import wait_for_writers
from force_control.ros.stamps import to_time
from force_control_bags.reader import Bag, TopicData
from force_control_bags.ros.message_types import message_class


def qos_from_metadata(profiles: list[dict[str, Any]]) -> QoSProfile:
    """The publishing QoS for a topic: its first recorded publisher's, keep-last 1000 if unknown."""
    if not profiles:
        return QoSProfile(depth=1000)
    p = profiles[0]
    reliability = ReliabilityPolicy.BEST_EFFORT if p.get('reliability') == 'best_effort' else ReliabilityPolicy.RELIABLE
    durability = (
        DurabilityPolicy.TRANSIENT_LOCAL if p.get('durability') == 'transient_local' else DurabilityPolicy.VOLATILE
    )
    history = HistoryPolicy.KEEP_ALL if p.get('history') == 'keep_all' else HistoryPolicy.KEEP_LAST
    depth = int(p.get('depth') or 0) or 1000
    return QoSProfile(history=history, depth=max(depth, 10), reliability=reliability, durability=durability)


def play(
    bag: Bag,
    data: Mapping[str, TopicData],
    rate: float = 1.0,
    loop: bool = False,
    clock_hz: float | None = None,
    start_offset_s: float = 0.0,
) -> int:
    """Publish every message of ``data``; returns how many were published."""
    rclpy.init()
    node = Node('force_bag_player')
    published = 0
    try:
        topics = {t: d for t, d in data.items() if not (clock_hz and t == '/clock')}
        publishers = {
            t: node.create_publisher(message_class(bag.topics[t].type_name), t, qos_from_metadata(bag.topics[t].qos))
            for t in topics
        }
        clock_pub = node.create_publisher(Clock, '/clock', 10) if clock_hz else None
        _wait_for_matches(node, publishers)
        while True:
            published += _play_once(node, topics, publishers, rate, clock_pub, clock_hz, start_offset_s)
            if not loop:
                break
        # Reliable subscribers must have the last messages before the writers go away.
        for publisher in publishers.values():
            publisher.wait_for_all_acked(Duration(seconds=10))
        return published
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


def _wait_for_matches(node: Node, publishers: Mapping[str, Any], timeout_s: float = 5.0) -> None:
    """Wait (bounded) until each topic has a matched subscriber and every discovered one is matched.

    Discovery of a new participant can take a second or more; publishing before it would send
    the first messages to nobody. With no subscriber at all, playback starts after the timeout.
    """
    if not wait_for_writers(node, publishers.values(), timeout_s, at_least=1):
        # These writers have matched; each reader's side of the match follows, and a reader
        # drops what comes before it (seen: a re-recorded bag without its first sample).
        time.sleep(MATCH_SETTLE_S)


def _play_once(
    node: Node,
    topics: Mapping[str, TopicData],
    publishers: Mapping[str, Any],
    rate: float,
    clock_pub: Any,
    clock_hz: float | None,
    start_offset_s: float,
) -> int:
    streams = [[(t, topic, i) for i, t in enumerate(d.log_time_ns)] for topic, d in topics.items()]
    merged = list(heapq.merge(*streams))
    if not merged:
        return 0
    first = merged[0][0] + round(start_offset_s * 1e9)
    wall_start = time.monotonic_ns()
    next_clock = 0
    count = 0
    for log_time, topic, index in merged:
        if log_time < first:
            continue
        due = wall_start + round((log_time - first) / rate)
        while True:
            now = time.monotonic_ns()
            if clock_pub is not None and now >= next_clock:
                bag_now = first + round((now - wall_start) * rate)
                clock_pub.publish(Clock(clock=to_time(bag_now)))
                next_clock = now + round(1e9 / (clock_hz or 1.0))
            if now >= due:
                break
            time.sleep(min((due - now) / 1e9, 0.005))
        publishers[topic].publish(topics[topic].payloads[index])
        count += 1
    return count
