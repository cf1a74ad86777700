"""SIGINT and SIGTERM set a node's stop request (force_control.ros.loop.StopRequest)."""

from __future__ import annotations

import subprocess
import sys
import textwrap

# In a process of its own: pytest keeps its own SIGINT handler.
SCRIPT = textwrap.dedent("""
    import signal
    from force_control.ros.loop import StopRequest
    for signum in (signal.SIGINT, signal.SIGTERM):
        stop = StopRequest()
        stop.install()
        before = stop.is_set()
        signal.raise_signal(signum)
        print(signal.Signals(signum).name, before, stop.is_set(), flush=True)
""")


def test_sigint_and_sigterm_set_the_stop_request() -> None:
    result = subprocess.run([sys.executable, '-c', SCRIPT], capture_output=True, text=True, timeout=60, check=False)
    assert result.returncode == 0, result.stderr
    assert result.stdout.splitlines() == ['SIGINT False True', 'SIGTERM False True']
