"""Test-wide set-up: ROS traffic stays on this machine, on a domain private to this run; a hung
test fails instead of hanging the run, and nothing the run started outlives it."""

from __future__ import annotations

import faulthandler
import os
import re
import signal
import subprocess
import sys
import threading
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pytest
from hypothesis import settings

# Set before anything imports rclpy, and inherited by every process a test starts. A domain of
# the run's own; under pytest-xdist (`make test`), one for each worker, three apart: a test's
# `force_experiment --jobs 2` runs its cases on the two domains after its own.
os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
DOMAINS_A_WORKER = 3
_worker = os.environ.get('PYTEST_XDIST_WORKER', '')  # gw0, gw1, ... ; '' without xdist
if _worker:
    _workers = int(os.environ['PYTEST_XDIST_WORKER_COUNT'])
    _runs = 100 // (DOMAINS_A_WORKER * _workers)  # the runs' choices of 1-100
    if _runs < 1:
        raise pytest.UsageError(
            f'--numprocesses {_workers}: each worker takes {DOMAINS_A_WORKER} of the ROS domains 1-100,'
            f' so at most {100 // DOMAINS_A_WORKER} workers'
        )
    _run = os.getppid()  # xdist's workers are the children of the run's own process
    _domain = 1 + (_run % _runs) * DOMAINS_A_WORKER * _workers + DOMAINS_A_WORKER * int(_worker.removeprefix('gw'))
    os.environ['ROS_DOMAIN_ID'] = str(_domain)
else:
    os.environ['ROS_DOMAIN_ID'] = str(1 + os.getpid() % 100)
os.environ.setdefault('AMENT_PREFIX_PATH', sys.prefix)

# The tests press Ctrl-C on the tools they start, as a user does. A suite started in the
# background by a non-interactive shell (`make test &` in a script) inherits SIGINT ignored,
# and so would every tool it starts (Python leaves an ignored SIGINT ignored): undo that here.
if signal.getsignal(signal.SIGINT) is signal.SIG_IGN:
    signal.signal(signal.SIGINT, signal.default_int_handler)

REPO = Path(__file__).resolve().parent
CONFIG = REPO / 'config'


def generated_section(text: str, opening: str, closing: str, body: str, where: str) -> str:
    """``text`` with what stands between the marker lines ``<!-- opening -->`` and ``<!-- closing -->``
    replaced by ``body``: the documents' generated parts (a test compares, ``__main__`` rewrites)."""
    pattern = re.compile(rf'(<!-- {re.escape(opening)} -->\n).*?(<!-- {re.escape(closing)} -->)', re.S)
    text, count = pattern.subn(lambda m: m[1] + body + '\n' + m[2], text)
    assert count == 1, f'{where} has no <!-- {opening} --> section'
    return text


@dataclass(frozen=True)
class GeneratedDoc:
    """A document whose marked sections ``render`` makes from the code: a test checks them
    (:meth:`check`), and ``script`` - the test file - run by hand rewrites them (:meth:`write`)."""

    path: Path
    render: Callable[[str], str]
    script: str  # repository-relative

    def check(self) -> None:
        text = self.path.read_text(encoding='utf-8')
        assert self.render(text) == text, (
            f'{self.path.relative_to(REPO)}: generated sections are stale: run '
            f'PYTHONPATH=.:src/sim_stage/test .venv/bin/python {self.script}'
        )

    def write(self) -> None:
        self.path.write_text(self.render(self.path.read_text(encoding='utf-8')), encoding='utf-8')
        print(f'updated {self.path}')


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


# A hung test fails after pyproject's `timeout` (pytest-timeout: SIGALRM raises in the test, so
# its fixtures still stop what it started). That needs the main thread back in Python; a hang
# inside a C call (a DDS call that never returns) is caught here instead, BACKSTOP_S later: every
# thread's stack is printed and the run ends at once, rather than silently when CI's own limit
# runs out. What the run had started is then killed by test/reaper.py.
BACKSTOP_S = 120.0
STDERR_FD = 2  # the terminal's stderr, duplicated at start (pytest captures fd 2 while a test runs)
REAPER: subprocess.Popen[bytes] | None = None


def pytest_configure(config: pytest.Config) -> None:
    global STDERR_FD, REAPER
    STDERR_FD = os.dup(2)
    REAPER = subprocess.Popen(
        [sys.executable, str(REPO / 'test' / 'reaper.py'), str(os.getpid())], stdin=subprocess.PIPE
    )


def pytest_unconfigure(config: pytest.Config) -> None:
    if REAPER is not None and REAPER.stdin is not None:
        REAPER.stdin.close()
        REAPER.wait(timeout=30)


def give_up(test: str, after_s: float) -> None:
    os.write(STDERR_FD, f'\n{test} still running {after_s:g} s after it started; the stacks, then the end\n'.encode())
    faulthandler.dump_traceback(file=STDERR_FD, all_threads=True)
    os._exit(3)


@pytest.fixture(autouse=True)
def hang_backstop(request: pytest.FixtureRequest) -> Iterator[None]:
    if not request.config.pluginmanager.hasplugin('timeout'):  # pytest-timeout missing: no timeouts
        yield
        return
    marker = request.node.get_closest_marker('timeout')
    option = request.config.getoption('timeout')  # --timeout, else pyproject's
    timeout_s = float(marker.args[0] if marker else option if option is not None else request.config.getini('timeout'))
    if timeout_s <= 0:  # no timeout asked for (--timeout 0): none here either
        yield
        return
    after_s = timeout_s + BACKSTOP_S
    # A Python thread needs the GIL, which a C call may hold while it hangs; faulthandler's own
    # watchdog does not, and ends the run a little later if the thread never got to.
    timer = threading.Timer(after_s, give_up, (request.node.nodeid, after_s))
    timer.daemon = True
    timer.start()
    faulthandler.dump_traceback_later(after_s + 30.0, exit=True, file=STDERR_FD)
    try:
        yield
    finally:
        faulthandler.cancel_dump_traceback_later()
        timer.cancel()
