"""Whether a node's writers have matched every reader the ROS graph shows on their topics.

The graph can show a reader before the writer's side of the DDS match is in, and a reliable,
volatile writer sends nothing to a reader it has not matched: a message published in between
is lost to that reader. What must not lose its first messages waits, bounded, until none is
left: the lockstep stage at a release (sim_stage.lockstep), the controller at its first sample
under sim time, force_bag play before its first message.
"""

from __future__ import annotations

import time
from collections.abc import Iterable
from typing import Any

from rclpy.node import Node


def unmatched_writers(node: Node, publishers: Iterable[Any], at_least: int = 0) -> list[str]:
    """The topics of ``publishers`` (``node``'s) that have matched fewer subscriptions than the
    graph shows on them, or than ``at_least``."""
    return [
        p.topic_name
        for p in publishers
        if p.get_subscription_count() < max(at_least, len(node.get_subscriptions_info_by_topic(p.topic_name)))
    ]


def wait_for_writers(node: Node, publishers: Iterable[Any], timeout_s: float, at_least: int = 0) -> list[str]:
    """Wait (wall clock, at most ``timeout_s``) until :func:`unmatched_writers` is empty; what
    was still unmatched at the timeout (empty: all matched). Blocks the caller's thread: DDS
    matches on its own threads."""
    publishers = list(publishers)
    deadline = time.monotonic() + timeout_s
    while (unmatched := unmatched_writers(node, publishers, at_least)) and time.monotonic() < deadline:
        time.sleep(0.01)
    return unmatched
