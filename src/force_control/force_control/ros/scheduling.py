"""Real-time scheduling for the loop's processes: the middleware's receive threads, and optionally all.

``receive_priority`` (default 10): the middleware's receive threads (Fast DDS names them
``dds.shm.<port>`` and ``dds.udp.<port>``) run under SCHED_FIFO where that is permitted, and a
one-line notice says so where it is not. They hand each arriving sample to its reader in
microseconds, so a real-time class costs the machine nothing; on the normal scheduler a
loaded machine left a controller's receive thread runnable but not running for 50-120 ms
while its own Python thread ran, and the samples waited in shared memory while the
controller's watch, finding none, latched a spurious stale stop.

``sched_priority``, off by default: every thread of the process. On a shared machine the
normal scheduler lets any busy process (the recorder, a compiler, another test) delay a tick
by milliseconds; under SCHED_FIFO the stage and the controller run the moment they are woken
(bench/realtime_loop.py --fifo shows the difference). Linux's real-time throttling
(kernel.sched_rt_runtime_us) still leaves the rest of the machine a share. Every thread of
the process gets the policy - rclpy's and Fast DDS's threads exist before the node does -
and threads started later inherit it. The receive threads stay above it when their priority
is higher.
No ROS imports.
"""

from __future__ import annotations

import os
import re
from pathlib import Path

from force_control.errors import ParamsError
from force_control.paramspec import ParamSpec

SCHEDULING_PARAMS: tuple[ParamSpec, ...] = (
    ParamSpec(
        'sched_priority',
        int,
        0,
        'SCHED_FIFO priority of every thread of this process (0: the normal scheduler); needs root or CAP_SYS_NICE',
        '',
        0,
        99,
        read_only=True,
    ),
    ParamSpec(
        'receive_priority',
        int,
        10,
        "SCHED_FIFO priority of the middleware's receive threads (0: the normal scheduler); "
        'where SCHED_FIFO is not permitted they stay on the normal scheduler, with a notice',
        '',
        0,
        99,
        read_only=True,
    ),
    ParamSpec('cpu_affinity', int, -1, 'the CPU this process runs on (-1: any)', '', -1, 4095, read_only=True),
)


def check_cpu(cpu: int) -> None:
    """ParamsError naming the CPU and the CPUs there are, if ``cpu`` is not one of them."""
    available = sorted(os.sched_getaffinity(0))
    if cpu not in available:
        msg = f"parameter 'cpu_affinity' = {cpu} is not a CPU of this machine: expected -1 or one of {available}"
        raise ParamsError(msg)


def _threads() -> list[int]:
    return [int(task.name) for task in Path('/proc/self/task').iterdir()]


def apply_scheduling(priority: int, cpu_affinity: int) -> str:
    """Give every thread of this process ``priority`` (SCHED_FIFO) and ``cpu_affinity``.

    Returns what was done, for the log ('' if nothing was asked). ParamsError with the reason
    and the remedy if the system refuses.
    """
    done = []
    if cpu_affinity >= 0:
        check_cpu(cpu_affinity)
        for thread in _threads():
            os.sched_setaffinity(thread, {cpu_affinity})
        done.append(f'on CPU {cpu_affinity}')
    if priority:
        try:
            for thread in _threads():
                os.sched_setscheduler(thread, os.SCHED_FIFO, os.sched_param(priority))
        except PermissionError:
            msg = (
                f"parameter 'sched_priority' = {priority}: SCHED_FIFO is not permitted for this "
                'process; run it as root or with CAP_SYS_NICE (or a RLIMIT_RTPRIO of at least '
                'the priority), or set sched_priority to 0'
            )
            raise ParamsError(msg) from None
        done.append(f'SCHED_FIFO priority {priority}')
    return ', '.join(done)


# Fast DDS's receive threads: one per shared-memory and per UDP listening port.
RECEIVE_THREAD = re.compile(r'dds\.(shm|udp)\.\d+')


def receive_threads() -> list[int]:
    """The ids of this process's middleware receive threads (by their names)."""
    found = []
    for task in Path('/proc/self/task').iterdir():
        try:
            name = (task / 'comm').read_text().strip()
        except OSError:  # the thread has ended
            continue
        if RECEIVE_THREAD.fullmatch(name):
            found.append(int(task.name))
    return found


def raise_receive_threads(priority: int, process_priority: int = 0) -> str:
    """Run the middleware's receive threads under SCHED_FIFO ``priority`` (above the process's
    own ``process_priority``, if that is higher); call it once the node exists (its
    participant's threads with it).

    Returns what the receive threads run under, for the log and /diagnostics: the normal
    scheduler when ``priority`` is 0, and with the reason when SCHED_FIFO is not permitted
    (that is no error: the loop runs, with less margin).
    """
    if priority == 0 or process_priority >= priority:
        return 'receive threads: as the process' if process_priority else 'receive threads: normal scheduler'
    threads = receive_threads()
    if not threads:
        return 'receive threads: none found (not Fast DDS?), normal scheduler'
    try:
        for thread in threads:
            os.sched_setscheduler(thread, os.SCHED_FIFO, os.sched_param(priority))
    except PermissionError:
        return (
            'receive threads: normal scheduler (SCHED_FIFO is not permitted: run as root or with '
            'CAP_SYS_NICE or an RLIMIT_RTPRIO of at least receive_priority, or set it to 0)'
        )
    return f'receive threads: SCHED_FIFO priority {priority} ({len(threads)})'


def schedule_process(sched_priority: int, cpu_affinity: int, receive_priority: int) -> tuple[str, bool]:
    """The three scheduling parameters applied (once the node exists): what the threads run
    under, for the log and /diagnostics, and whether SCHED_FIFO was refused for the receive
    threads (a notice, not an error). ParamsError as :func:`apply_scheduling`."""
    process = apply_scheduling(sched_priority, cpu_affinity)
    receive = raise_receive_threads(receive_priority, sched_priority)
    return '; '.join(part for part in (process, receive) if part), 'not permitted' in receive
