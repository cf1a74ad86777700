"""The graph with the standard ROS tools beside it: what a user meets first.

The ``ros2`` CLI is emulated by ``cli_like.py``: a daemon node without parameter services for
the whole test, and short-lived processes, one after another, that each make one call and exit.
"""

from __future__ import annotations

import contextlib
import os
import re
import signal
import subprocess
import sys
import time
import warnings
from pathlib import Path

import numpy as np

from conftest import CONFIG
from force_control_bags import decode as cdr
from force_control_bags.reader import open_bag, read_topics
from rosgraph import Processes, graph, write_params

CLI_LIKE = Path(__file__).with_name('cli_like.py')
WRENCH = '/force_torque_sensor_broadcaster/wrench'
STAGE_FILE = CONFIG / 'jhu_stage.yaml'
CLK_TCK = os.sysconf('SC_CLK_TCK')
BESIDE_S = 40.0  # how long the recorder sits beside the CLI-like processes (s)
CALLER_S = 60.0  # a CLI-like process taking longer has hung: its own timeouts are 10 s a step


def cli(procs: Processes, name: str, *args: str) -> subprocess.Popen[bytes]:
    """A ``ros2``-like process (cli_like.py VERB ARGS) of the test's group."""
    return procs.spawn([sys.executable, str(CLI_LIKE), *args], name, dict(os.environ))


def cpu_seconds(pid: int) -> float:
    """User + system CPU time a process has used so far (s), from /proc."""
    fields = Path(f'/proc/{pid}/stat').read_text(encoding='ascii').rsplit(')', 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / CLK_TCK


def test_the_recorder_stays_flat_beside_nodes_without_parameter_services(procs: Processes, tmp_path: Path) -> None:
    """A minute beside a CLI daemon and a stream of one-call processes: the recorder holds no
    growing set of clients, its CPU stays flat, it loses no sample and exits cleanly."""
    params = write_params(
        tmp_path / 'p.yaml',
        {
            'bag_recorder': {
                'output_dir': str(tmp_path / 'bags'),
                'bag_name': 'beside',
                'topics': f'{WRENCH},/joint_states',
            }
        },
    )
    with graph() as g:
        cli(procs, 'daemon', 'daemon')
        recorder = procs.start('bag_recorder', '--params-file', str(params), name='recorder')
        stage = procs.start('sim_stage', '--params-file', str(STAGE_FILE), '-p', 'initial_force_n:=0.3', name='stage')

        def recording() -> bool:  # beside the daemon on a loaded machine the first answer may take a while
            return int(g.recorder_status(60.0)['messages'].get(WRENCH, 0)) > 0

        assert g.spin_until(recording, 60.0), procs.log('recorder')
        verbs = [
            ('param-get', '/sim_stage', 'stiffness_n_per_m'),
            ('param-node', '/sim_stage', 'mode'),
            ('service-call', '/bag_recorder/status'),
            ('param-describe', '/bag_recorder', 'topics'),
        ]
        windows: list[float] = []  # recorder CPU seconds per 10 s
        started = time.monotonic()
        window_start, window_cpu = started, cpu_seconds(recorder.pid)
        count = 0
        hung: list[str] = []
        while time.monotonic() - started < BESIDE_S:
            verb = verbs[count % len(verbs)]
            caller = cli(procs, f'cli_{count}', *verb)
            called = time.monotonic()
            while caller.poll() is None and time.monotonic() - called < CALLER_S:
                g.spin_for(0.1)
            if caller.poll() is None:
                # Past its own timeouts, so held inside its own rclpy or DDS calls, which no node
                # of ours can cause. A user would Ctrl-C it. Its time counts neither as time beside
                # nor in a CPU window. Its stacks to its log first: SIGTERM would end it unprinted.
                caller.send_signal(signal.SIGUSR1)
                g.spin_for(1.0)
                procs.stop(caller)
                hung.append(f'{" ".join(verb)}:\n{procs.log(f"cli_{count}")}')
                started += time.monotonic() - called
                window_start, window_cpu = time.monotonic(), cpu_seconds(recorder.pid)
            else:
                assert caller.returncode == 0, procs.log(f'cli_{count}')
            count += 1
            if time.monotonic() - window_start >= 10.0:
                now_cpu = cpu_seconds(recorder.pid)
                windows.append((now_cpu - window_cpu) / (time.monotonic() - window_start) * 10.0)
                window_start, window_cpu = time.monotonic(), now_cpu
        # Each parameter request uses two clients, destroyed when it ends; a few may be in flight.
        clients = g.probe.get_client_names_and_types_by_node('bag_recorder', '/')
        assert len(clients) <= 16, f'{len(clients)} clients after {count} CLI-like processes'
    if hung:
        warnings.warn(f'{len(hung)} of {count} CLI-like processes hung:\n' + '\n'.join(hung), stacklevel=1)
    assert count >= 10 and len(hung) <= 1 and len(windows) >= 3
    # CPU per window is set by the message rate, not by time or by how many nodes came and went
    # (with the leak: 8 % of a core climbing to 96 % within 74 s, so past 2x + 0.5 within 40 s).
    assert windows[-1] <= 2.0 * windows[0] + 0.5, windows
    assert procs.stop(stage) == 0
    recorder.send_signal(signal.SIGINT)
    # A healthy recorder drains for 0.5 s and closes (with the leak this took 11 to 96 s); the
    # bound is for a hang only, since a loaded machine may take seconds.
    assert recorder.wait(timeout=60) == 0, procs.log('recorder')
    stamps = cdr.wrench_stamped(read_topics(open_bag(tmp_path / 'bags' / 'beside'), [WRENCH])[WRENCH].payloads)[
        'stamp_ns'
    ]
    steps = np.diff(stamps.astype(np.int64))
    # Every sample of the stage's 1 kHz from the first to the last, and at least the time beside.
    assert stamps.size > BESIDE_S * 1000 and np.all(steps == 1_000_000), (stamps.size, np.unique(steps)[:10])


def ports_mapped_by(procs: Processes, name: str, environ: dict[str, str]) -> set[str]:
    """The Fast DDS shared-memory port segments a ``force_param`` waiting 4 s for an absent node
    had mapped while it ran (/proc/PID/maps): with no other participant to send to, its own.
    Mapped, not merely present in /dev/shm: a segment left by an earlier participant of the
    same port number is reused as it is."""
    caller = procs.spawn(
        [str(Path(sys.prefix) / 'bin' / 'force_param'), 'get', '/nobody', 'k_f', '--timeout', '4'], name, environ
    )
    mapped: set[str] = set()
    maps = Path(f'/proc/{caller.pid}/maps')
    while caller.poll() is None:
        with contextlib.suppress(OSError):  # it may end between the poll and the read
            mapped |= set(re.findall(r'fastrtps_port\d+', maps.read_text(encoding='utf-8', errors='replace')))
        time.sleep(0.05)
    assert caller.returncode == 2, procs.log(name)  # the node is not found, as asked
    return mapped


def test_force_param_joins_without_a_shared_memory_port_for_the_loop_to_open(procs: Processes, tmp_path: Path) -> None:
    """force_param announces UDP locators only (config/fastdds_udp_data.xml), so no node of the
    loop ever opens a shared-memory port for it - the open whose health check can stall every
    publish of the opener for 333 ms (doc/ros2_tools.md). A participant on Fast DDS's defaults
    (a user's own profile, here one without a participant profile) makes one at once; and a
    user's choice of profile holds."""
    assert ports_mapped_by(procs, 'ours', dict(os.environ)) == set()
    defaults = tmp_path / 'defaults.xml'
    defaults.write_text(
        '<?xml version="1.0" encoding="UTF-8" ?>\n'
        '<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles"><profiles/></dds>\n',
        encoding='utf-8',
    )
    assert ports_mapped_by(procs, 'users', {**os.environ, 'FASTRTPS_DEFAULT_PROFILES_FILE': str(defaults)})
