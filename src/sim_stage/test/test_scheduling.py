"""sched_priority and cpu_affinity: off by default, applied to every thread, refused clearly;
receive_priority: the middleware's receive threads alone, by default, a notice where refused."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import pytest

from force_control.errors import ParamsError
from force_control.ros.scheduling import RECEIVE_THREAD, apply_scheduling, check_cpu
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
    return list(policies_by_thread(pid).values())


def policies_by_thread(pid: int) -> dict[str, int]:
    """Each thread's scheduling policy, by its name (suffixed with its id: names repeat)."""
    policies = {}
    for task in Path(f'/proc/{pid}/task').iterdir():
        name = (task / 'comm').read_text().strip()
        policies[f'{name}#{task.name}'] = int((task / 'stat').read_text().rsplit(')', 1)[1].split()[38])
    return policies


def test_by_default_only_the_receive_threads_run_fifo_and_the_log_says_so(tmp_path: Path) -> None:
    if not fifo_permitted():
        pytest.skip('SCHED_FIFO is not permitted on this machine')
    group: Processes
    with processes(tmp_path) as group:
        stage = group.start('sim_stage', name='sim_stage')
        deadline = time.monotonic() + 30
        while 'receive threads' not in group.log('sim_stage') and time.monotonic() < deadline:
            time.sleep(0.1)
        assert 'receive threads: SCHED_FIFO priority 10' in group.log('sim_stage'), group.log('sim_stage')
        policies = policies_by_thread(stage.pid)
        receive = {n: p for n, p in policies.items() if RECEIVE_THREAD.fullmatch(n.split('#')[0])}
        assert receive and set(receive.values()) == {SCHED_FIFO}, policies
        others = {n: p for n, p in policies.items() if n not in receive}
        assert others and SCHED_FIFO not in others.values(), 'the Python thread and the rest stay normal'


def test_receive_threads_refused_fifo_stay_normal_with_a_notice_not_an_error() -> None:
    if not fifo_permitted() or shutil.which('setpriv') is None:
        pytest.skip('needs SCHED_FIFO permitted, and setpriv (util-linux) to take it away')
    # A process without CAP_SYS_NICE (setpriv drops it) with a Fast DDS participant asks.
    script = (
        'import rclpy\n'
        'from rclpy.node import Node\n'
        'from force_control.ros.scheduling import raise_receive_threads\n'
        'rclpy.init()\n'
        "node = Node('unprivileged')\n"
        'print(raise_receive_threads(10))\n'
        'node.destroy_node()\n'
        'rclpy.try_shutdown()\n'
    )
    done = subprocess.run(
        ['setpriv', '--inh-caps=-sys_nice', '--bounding-set=-sys_nice', sys.executable, '-c', script],
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )
    assert done.returncode == 0, done.stderr
    said = done.stdout.strip().splitlines()[-1]
    assert said.startswith('receive threads: normal scheduler (SCHED_FIFO is not permitted'), said
    assert 'receive_priority' in said


def test_a_sched_priority_out_of_range_stops_the_node_naming_the_range(tmp_path: Path) -> None:
    with processes(tmp_path) as group:
        stage = group.start('sim_stage', '-p', 'sched_priority:=100', name='sim_stage')
        assert stage.wait(timeout=60) == 2
        assert "parameter 'sched_priority'" in group.log('sim_stage') and '[0, 99]' in group.log('sim_stage')
