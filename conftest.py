"""Test-wide set-up: ROS traffic stays on this machine, on a domain private to this run."""

from __future__ import annotations

import os
import signal
import sys
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
from hypothesis import settings

# Set before anything imports rclpy, and inherited by every process a test starts.
os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
os.environ['ROS_DOMAIN_ID'] = str(1 + os.getpid() % 100)
os.environ.setdefault('AMENT_PREFIX_PATH', sys.prefix)

# The tests press Ctrl-C on the tools they start, as a user does. A suite started in the
# background by a non-interactive shell (`make test &` in a script) inherits SIGINT ignored,
# and so would every tool it starts (Python leaves an ignored SIGINT ignored): undo that here.
if signal.getsignal(signal.SIGINT) is signal.SIG_IGN:
    signal.signal(signal.SIGINT, signal.default_int_handler)

REPO = Path(__file__).resolve().parent
CONFIG = REPO / 'config'

# Property tests explore new examples on every local run; CI replays a fixed set so that a
# submission's verdict does not depend on luck. `CI=true make test` shows what CI will see.
# No deadline: a per-example wall-clock limit fails on a loaded machine (a first call that
# compiles a kernel, a descheduled process), which says nothing about the code.
settings.register_profile('ci', derandomize=True, print_blob=True, deadline=None)
settings.register_profile('dev', print_blob=True, deadline=None)
settings.load_profile('ci' if os.environ.get('CI') else 'dev')


@pytest.fixture
def procs(tmp_path: Path) -> Iterator[Any]:
    """rosgraph.Processes for the test's node processes, all stopped when it ends."""
    from rosgraph import processes  # imported here: rclpy must load after the settings above

    with processes(tmp_path) as group:
        yield group
