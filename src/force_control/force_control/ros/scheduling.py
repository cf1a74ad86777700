"""Optional real-time scheduling for the loop's processes: SCHED_FIFO priority and CPU affinity.

Off by default. On a shared machine the normal scheduler lets any busy process (the recorder,
a compiler, another test) delay a tick by milliseconds; under SCHED_FIFO the stage's pacing
thread and the controller run the moment they are woken (bench/realtime_loop.py --fifo shows
the difference). Linux's real-time throttling (kernel.sched_rt_runtime_us) still leaves the
rest of the machine a share. Every thread of the process gets the policy - rclpy's and Fast
DDS's threads exist before the node does - and threads started later inherit it.
No ROS imports.
"""

from __future__ import annotations

import os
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
