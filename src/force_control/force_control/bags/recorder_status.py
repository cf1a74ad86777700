"""The bag recorder's ``~/status`` answer: the YAML mapping it writes and what a reader makes of it.

The answer is one flow-style YAML mapping: the bag's path, the messages written per topic, the
publishers the recorder has matched per topic and, once a write has failed, the error. A
supervisor starts a lockstep stage paused and releases it once :func:`unmatched_topics` of that
answer is empty, so the bag holds the run from its first sample.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import yaml


def status_message(
    bag: Path, messages: Mapping[str, int], matched_publishers: Mapping[str, int], error: str | None
) -> str:
    """The ``~/status`` text: ``bag``, ``messages`` and ``matched_publishers`` per topic, ``error`` if any."""
    return yaml.safe_dump(
        {
            'bag': str(bag),
            'messages': dict(messages),
            'matched_publishers': dict(matched_publishers),
            **({'error': error} if error else {}),
        },
        default_flow_style=True,
        width=1_000_000,  # one line, however many topics
    ).strip()


def unmatched_topics(status: dict[str, Any], publishers: dict[str, int]) -> list[str]:
    """The topics of ``publishers`` (topic -> publishers seen in the graph) that the recorder
    whose ``~/status`` answered ``status`` (its parsed YAML) has not matched every publisher of yet."""
    matched = status.get('matched_publishers', {})
    return [topic for topic, count in sorted(publishers.items()) if matched.get(topic, 0) < count]
