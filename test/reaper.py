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
from typing import NamedTuple

POLL_S = 0.5


class Process(NamedTuple):
    parent: int
    started: str  # clock ticks since boot: with the pid, which process this is
    state: str  # 'Z': a zombie, already dead


def processes() -> dict[int, Process]:
    """Every process on the machine, from one pass over /proc."""
    table = {}
    for entry in os.listdir('/proc'):
        if entry.isdigit():
            try:
                stat = Path(f'/proc/{entry}/stat').read_text(encoding='ascii')
            except OSError:  # gone meanwhile
                continue
            fields = stat.rsplit(')', 1)[1].split()  # after the command, which may hold anything
            table[int(entry)] = Process(int(fields[1]), fields[19], fields[0])
    return table


def descendants(table: dict[int, Process], pid: int) -> dict[int, str]:
    """Every process of ``table`` below ``pid``, with its start time."""
    children: dict[int, list[int]] = {}
    for child, process in table.items():
        children.setdefault(process.parent, []).append(child)
    found: dict[int, str] = {}
    queue = list(children.get(pid, []))
    while queue:
        child = queue.pop()
        found[child] = table[child].started
        queue.extend(children.get(child, []))
    return found


def alive(table: dict[int, Process], seen: dict[int, str]) -> dict[int, str]:
    """The noted processes still running: same pid, same start time, not a zombie."""
    return {
        pid: started
        for pid, started in seen.items()
        if pid in table and table[pid].started == started and table[pid].state != 'Z'
    }


def main(run_pid: int) -> int:
    # Ctrl-C, or a SIGTERM to the whole group, is for the run: the reaper's work starts when it ends.
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
    seen: dict[int, str] = {}
    while True:
        closed = bool(select.select([sys.stdin], [], [], POLL_S)[0])
        # Once more after the pipe closed: the run may still be there, closing, with its last ones.
        table = processes()
        seen = alive(table, {**seen, **descendants(table, run_pid)})
        if closed:
            break
    seen.pop(os.getpid(), None)
    killed = []
    for pid in seen:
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
