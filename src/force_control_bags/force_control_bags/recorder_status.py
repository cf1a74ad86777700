"""The bag recorder's ``~/status`` answer: the YAML mapping it writes and what a reader makes of it.

The answer is one flow-style YAML mapping: the bag's path, the messages written per topic, the
publishers the recorder has matched per topic, the publishing nodes that have proven the match
on their side too (force_control_bags.ros.writer_proof) and, once a write has failed, the error. A
supervisor starts a lockstep stage paused and releases it once :func:`unmatched_topics` of that
answer is empty, so the bag holds the run from its first sample. :func:`wait_until_quiet` is
the wait for a recorder's counts to stop moving, from inside (composed) or outside (supervisor).
"""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

import yaml


def status_message(
    bag: Path,
    messages: Mapping[str, int],
    matched_publishers: Mapping[str, int],
    error: str | None,
    proven_nodes: Mapping[str, int] | None = None,
) -> str:
    """The ``~/status`` text: ``bag``, ``messages``, ``matched_publishers`` and ``proven_nodes``
    per topic, ``error`` if any."""
    return yaml.safe_dump(
        {
            'bag': str(bag),
            'messages': dict(messages),
            'matched_publishers': dict(matched_publishers),
            'proven_nodes': dict(proven_nodes or {}),
            **({'error': error} if error else {}),
        },
        default_flow_style=True,
        width=1_000_000,  # one line, however many topics
    ).strip()


def unmatched_topics(
    status: dict[str, Any], publishers: dict[str, int], publishing_nodes: dict[str, int] | None = None
) -> list[str]:
    """The topics of ``publishers`` (topic -> publishers seen in the graph) that the recorder
    whose ``~/status`` answered ``status`` (its parsed YAML) has not matched every publisher of
    yet - or, with ``publishing_nodes`` (topic -> the nodes publishing it), whose every
    publishing node has not proven the match on its side yet."""
    matched = status.get('matched_publishers', {})
    proven = status.get('proven_nodes', {})
    return [
        topic
        for topic, count in sorted(publishers.items())
        if matched.get(topic, 0) < count
        or (publishing_nodes is not None and proven.get(topic, 0) < publishing_nodes.get(topic, 0))
    ]


def wait_until_quiet(
    counts: Callable[[], Mapping[str, int]], step: Callable[[], object], quiet_s: float, limit_s: float
) -> list[str]:
    """Call ``step`` until ``counts()`` (messages written per topic) has not moved for ``quiet_s``,
    ``limit_s`` at most: the topics still moving when it gave up, [] once quiet."""
    deadline = time.monotonic() + limit_s
    start = last = dict(counts())
    quiet_since = time.monotonic()
    while time.monotonic() - quiet_since < quiet_s:
        if time.monotonic() > deadline:
            return sorted(topic for topic, n in last.items() if n != start.get(topic))
        step()
        now = dict(counts())
        if now != last:
            last, quiet_since = now, time.monotonic()
    return []
