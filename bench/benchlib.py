"""What the ROS benchmarks share: a private ROS domain, the spin mode, CPU from /proc."""

from __future__ import annotations

import os
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from force_control.ros.loop import SPIN_ENV

TICKS_PER_S = os.sysconf('SC_CLK_TCK')


def private_ros_environment() -> None:
    """DDS stays on this machine, on a domain of this run's own (unless the caller chose one)."""
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    os.environ.setdefault('ROS_DOMAIN_ID', str(150 + os.getpid() % 50))


@contextmanager
def spin_mode(spin: str) -> Iterator[None]:
    """Nodes started inside spin with ``spin``: 'hot' (HotLoop) or 'executor' (the baseline)."""
    os.environ[SPIN_ENV] = spin
    try:
        yield
    finally:
        del os.environ[SPIN_ENV]


def cpu_seconds(pid: int) -> float:
    """User + system CPU time of process ``pid`` so far (s)."""
    fields = Path(f'/proc/{pid}/stat').read_text().rsplit(')', 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / TICKS_PER_S
