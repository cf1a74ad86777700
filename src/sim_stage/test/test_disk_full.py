"""A full disk while recording: the recorder says so and keeps what it wrote; the loop runs on.

The bag is written to a 2 MiB tmpfs that the test mounts (root only; skipped otherwise) under
a real-time graph of three processes: about three seconds of the graph fill it. The recorder
must log the failure and report it on ``~/status``, keep taking messages (so the graph is not
held up) and exit with status 1 when stopped, without a traceback; the stage and the
controller must not notice; and ``force_bag reindex`` on a copy of the bag must recover an
unbroken run of samples from its start.
"""

from __future__ import annotations

import os
import shutil
import subprocess
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

from conftest import CONFIG
from force_control.protocol import STATE_FIELDS
from force_control.ros.wire_read import decode_controller_state
from force_control_bags.reader import open_bag
from force_control_bags.repair import reindex
from force_control_bags.run import load_run
from force_control_msgs.msg import ControllerState
from rosgraph import RELIABLE
from sim_stage.graph.spec import CONTROLLER, RECORDER
from sim_stage.graph.supervisor import Supervisor

STOP = STATE_FIELDS.index('stop')


@pytest.fixture
def small_disk(tmp_path: Path) -> Iterator[Path]:
    if os.geteuid() != 0:
        pytest.skip('mounting a small tmpfs needs root')
    mount = tmp_path / 'small_disk'
    mount.mkdir()
    result = subprocess.run(
        ['mount', '-t', 'tmpfs', '-o', 'size=2m', 'tmpfs', str(mount)], capture_output=True, text=True, check=False
    )
    if result.returncode != 0:
        pytest.skip(f'cannot mount a tmpfs here: {result.stderr.strip()}')
    try:
        yield mount
    finally:
        subprocess.run(['umount', '-l', str(mount)], check=False)


def test_a_full_disk_ends_the_bag_not_the_loop(small_disk: Path, tmp_path: Path) -> None:
    with Supervisor(
        'realtime',
        tmp_path / 'logs',
        params_files=[CONFIG / 'sine_test.yaml'],
        overlay={
            RECORDER: {'output_dir': str(small_disk), 'bag_name': 'full', 'chunk_size': 65536},
            # Not 20 ms, nor 100: this shared machine stalls a process that long under load. A graph
            # held up by the failing recorder is caught by the loop's rate below, not by this stop.
            CONTROLLER: {'sensor_timeout_ms': 1000.0},
        },
    ) as g:
        g.start()
        states: list[tuple[float, ...]] = []
        g.probe.node.create_subscription(
            ControllerState,
            f'/{CONTROLLER}/state',
            lambda data: states.append(decode_controller_state(bytes(data))),
            RELIABLE,
            raw=True,
        )
        g.wait_until(lambda: 'error' in g.probe.recorder_status(), 120.0, 'the disk to fill')
        error = g.probe.recorder_status()['error']
        assert 'No space left on device' in error and 'force_bag reindex' in error
        count = len(states)
        g.wait_until(lambda: len(states) > count + 1000, 60.0, 'the loop to run on')
        g.check_alive()  # every process, the recorder too, still runs
        assert all(s[STOP] == 0 for s in states), 'and never stopped'
        codes = g.stop()
    assert codes == [0, 0, 1], 'stage and controller clean; the recorder says its bag is incomplete'
    log = (tmp_path / 'logs' / f'{RECORDER}.log').read_text()
    assert 'Traceback' not in log, log
    assert sum('recording stopped after' in line for line in log.splitlines()) == 1, log
    assert 'bag incomplete' in log

    recovered = tmp_path / 'recovered'
    shutil.copytree(small_disk / 'full', recovered)
    reindex(recovered)
    run = load_run(open_bag(recovered))
    stamps = np.round(run.column('stamp_s') * 1e9).astype(np.int64)
    assert len(stamps) > 500, 'most of what fitted on the disk is back'
    assert np.all(np.diff(stamps) > 0)
