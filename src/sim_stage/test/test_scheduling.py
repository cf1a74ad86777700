"""sched_priority and cpu_affinity: off by default, applied to every thread, refused clearly."""

from __future__ import annotations

import os
import time
from pathlib import Path

import pytest

from force_control.errors import ParamsError
from force_control.ros.scheduling import apply_scheduling, check_cpu
from rosgraph import Processes, processes

SCHED_FIFO = 1  # the policy number in /proc/<pid>/task/<tid>/stat (field 41)


def fifo_permitted() -> bool:
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(1))
    except PermissionError:
        return False
    os.sched_setscheduler(0, os.SCHED_OTHER, os.sched_param(0))
    return True


def test_nothing_asked_changes_nothing() -> None:
    policy, cpus = os.sched_getscheduler(0), os.sched_getaffinity(0)
    assert apply_scheduling(0, -1) == ''
    assert (os.sched_getscheduler(0), os.sched_getaffinity(0)) == (policy, cpus)


@pytest.mark.parametrize('cpu', [9999, -2])
def test_a_cpu_that_is_not_there_names_the_value_and_the_cpus_there_are(cpu: int) -> None:
    with pytest.raises(
        ParamsError, match=rf"cpu_affinity' = {cpu} is not a CPU of this machine: expected -1 or one of \[0"
    ):
        check_cpu(cpu)


def test_sched_fifo_refused_says_why_and_what_to_do() -> None:
    if os.geteuid() != 0:
        pytest.skip('needs root to become an unprivileged user')
    read, write = os.pipe()
    child = os.fork()
    if child == 0:  # an unprivileged process (nobody, no RLIMIT_RTPRIO) asks for SCHED_FIFO
        try:
            os.setgid(65534)
            os.setuid(65534)
            apply_scheduling(10, -1)
            os.write(write, b'accepted')
        except ParamsError as exc:
            os.write(write, str(exc).encode())
        finally:
            os._exit(0)
    os.close(write)
    os.waitpid(child, 0)
    with os.fdopen(read) as pipe:
        said = pipe.read()
    assert said.startswith("parameter 'sched_priority' = 10: SCHED_FIFO is not permitted"), said
    assert 'CAP_SYS_NICE' in said and 'set sched_priority to 0' in said


def thread_policies(pid: int) -> list[int]:
    return [
        int((task / 'stat').read_text().rsplit(')', 1)[1].split()[38]) for task in Path(f'/proc/{pid}/task').iterdir()
    ]


def test_the_stage_process_runs_every_thread_fifo_on_the_cpu_asked(tmp_path: Path) -> None:
    if not fifo_permitted():
        pytest.skip('SCHED_FIFO is not permitted on this machine')
    group: Processes
    with processes(tmp_path) as group:
        stage = group.start('sim_stage', '-p', 'sched_priority:=5', '-p', 'cpu_affinity:=0', name='sim_stage')
        deadline = time.monotonic() + 30
        while 'SCHED_FIFO' not in group.log('sim_stage') and time.monotonic() < deadline:
            time.sleep(0.1)
        assert 'on CPU 0, SCHED_FIFO priority 5' in group.log('sim_stage')
        policies = thread_policies(stage.pid)
        assert len(policies) > 3 and set(policies) == {SCHED_FIFO}, 'rclpy, Fast DDS and pacing threads too'
        allowed = Path(f'/proc/{stage.pid}/status').read_text().split('Cpus_allowed_list:')[1].split()[0]
        assert allowed == '0'


def test_a_sched_priority_out_of_range_stops_the_node_naming_the_range(tmp_path: Path) -> None:
    with processes(tmp_path) as group:
        stage = group.start('sim_stage', '-p', 'sched_priority:=100', name='sim_stage')
        assert stage.wait(timeout=60) == 2
        assert "parameter 'sched_priority'" in group.log('sim_stage') and '[0, 99]' in group.log('sim_stage')
