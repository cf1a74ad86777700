"""The test run's reaper: once the run's process is gone, however it went, nothing it started lives on.

conftest.py starts this at the beginning of a run with a pipe on its stdin and the run's pid as
its argument. Each half second it notes every process below the run (by parent links, whatever
session or process group a test put it in). When the pipe closes - at the end of the run, or
when the run was ended abruptly (a hang's backstop, a signal, a crash) and no fixture could
stop what its test had started - it kills each noted process still alive, checked by its start
time so that a reused pid is left alone.

    python test/reaper.py PID < pipe
"""

from __future__ import annotations

import os
import select
import signal
import sys
from pathlib import Path

POLL_S = 0.5


def stat_fields(pid: int | str) -> list[str] | None:
    """The fields of /proc/PID/stat after the command (field 4, the parent, is [1]), or None."""
    try:
        return Path(f'/proc/{pid}/stat').read_text(encoding='ascii').rsplit(')', 1)[1].split()
    except OSError:
        return None


def descendants(pid: int) -> dict[int, str]:
    """Every live process below ``pid``, with its start time (clock ticks since boot)."""
    children: dict[int, list[tuple[int, str]]] = {}
    for entry in os.listdir('/proc'):
        if entry.isdigit() and (fields := stat_fields(entry)) is not None:
            children.setdefault(int(fields[1]), []).append((int(entry), fields[19]))
    found: dict[int, str] = {}
    queue = list(children.get(pid, []))
    while queue:
        child, started = queue.pop()
        found[child] = started
        queue.extend(children.get(child, []))
    return found


def main(run_pid: int) -> int:
    # Ctrl-C, or a SIGTERM to the whole group, is for the run: the reaper's work starts when it ends.
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
    seen: dict[int, str] = {}
    while not select.select([sys.stdin], [], [], POLL_S)[0]:
        seen.update(descendants(run_pid))
        seen = {pid: started for pid, started in seen.items() if stat_fields(pid) is not None}
    seen.update(descendants(run_pid))  # the run may still be there, closing: its last ones too
    seen.pop(os.getpid(), None)
    killed = []
    for pid, started in seen.items():
        fields = stat_fields(pid)
        if fields is not None and fields[19] == started and fields[0] != 'Z':
            try:
                name = Path(f'/proc/{pid}/comm').read_text(encoding='utf-8').strip()
                os.kill(pid, signal.SIGKILL)
                killed.append(f'{pid} ({name})')
            except OSError:
                pass
    if killed:
        print(f'reaper: killed {len(killed)} processes the test run left running: {", ".join(killed)}', file=sys.stderr)
    return 0


if __name__ == '__main__':
    raise SystemExit(main(int(sys.argv[1])))
