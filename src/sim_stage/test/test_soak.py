"""Soak: an hour of simulated time through the real node graph, in lockstep.

TTCA follows a seeded random multisine for SOAK_S seconds of simulated time (default 3600:
exactly 3.6 M samples, the stage holding at ``hold_at_s``) with the recorder recording
everything. The run must end with no NaN in the controller's state, gamma_hat inside its
projection bounds, the peak force error within a bound derived from the offline simulator,
no safe stop, every sample of every per-sample topic in the bag with consecutive stamps, and
the graph's resident memory flat between the end of the warm-up and the end of the run.

Opt-in (``slow``; the default run deselects it), a quarter to half an hour of wall time for the
full hour here, depending on the load:

    SOAK_S=3600 .venv/bin/python -m pytest -m slow -s src/sim_stage/test/test_soak.py   # or: make test-slow

``SOAK_S=60`` tries it in about a minute; ``-s`` shows the progress lines.

The graph runs composed (sim_stage.graph.composed: the three nodes in one process, one loop):
three to four times faster than one process per node, which would make the hour take most of
an hour of wall time, and the same nodes, parameters and bytes on the wire (test_experiment_ros
checks the bags are byte-identical). ``SOAK_PROCESSES=1`` runs one process per node instead.
"""

from __future__ import annotations

import math
import os
import shutil
import time
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from conftest import CONFIG
from force_control import protocol
from force_control.config import load_controller
from force_control.core.controller import ControllerConfig
from force_control.core.reference import evaluate
from force_control_bags import decode as cdr
from force_control_bags.chunks import iter_topic_buffers
from force_control_bags.reader import Bag, open_bag
from force_control_bags.run import FIELD, STATE_TOPIC
from sim_stage.graph.pacing import paced_topics
from sim_stage.graph.spec import CONTROLLER, RECORDER, STAGE
from sim_stage.graph.supervisor import Supervisor
from sim_stage.offline import simulate
from sim_stage.stage_config import StageConfig, load_stage

SOAK_S = float(os.environ.get('SOAK_S', '3600'))
PROCESSES = os.environ.get('SOAK_PROCESSES', '') not in ('', '0')
WARM_UP_S = min(60.0, SOAK_S / 2)  # the memory baseline and the start of the steady-state window
RUN_TOPICS = paced_topics('velocity')  # the topics with one message per sample of this graph
OFFLINE_STEADY_S = 600.0  # the offline stretch the error bound is derived from, after the warm-up
# The peak error predicted offline is scaled by how much more the reference can excite the loop
# than it did in the offline stretch (sup |fd_ddot| over all time / its max in the stretch: the
# lagging inner velocity loop's error follows fd_ddot) and then given this margin for what the
# scaling does not capture (an hour's rarer meetings of sensor noise and friction reversals).
# A loop that drifts or loses stability shows a multiple of the bound, not a fraction more.
ERROR_MARGIN = 1.25
RSS_GROWTH_LIMIT_KB = 20 * 1024  # or 10 % of the baseline, whichever is larger
CHECK_EVERY_S = 60.0  # simulated: progress line, RSS sample
STALL_TIMEOUT_S = 900.0  # wall time one CHECK_EVERY_S of simulated time may take: a hang guard

REFERENCE = {
    'reference.type': 'multisine',
    'reference.offset_n': 0.3,
    'reference.amplitude_n': 0.2,
    'reference.frequency_hz': 0.1,
    'reference.frequency_end_hz': 2.0,
    'reference.components': 5,
    'reference.seed': 20260107,
}
CONTROLLER_FILES = [CONFIG / 'outer_force_controller.yaml']
STAGE_FILES = [CONFIG / 'jhu_stage.yaml']
WRENCH, JOINTS, COMMAND, CLOCK = (
    '/' + protocol.WRENCH_TOPIC,
    '/' + protocol.JOINT_STATES_TOPIC,
    '/' + protocol.COMMAND_TOPIC,
    protocol.CLOCK_TOPIC,
)
PIECE_CHUNKS = 64  # about 50 MB of the bag in memory at a time


def rss_kb(pid: int) -> int:
    """VmRSS of a process (kB)."""
    for line in Path(f'/proc/{pid}/status').read_text().splitlines():
        if line.startswith('VmRSS:'):
            return int(line.split()[1])
    msg = f'no VmRSS for pid {pid}'
    raise AssertionError(msg)


@dataclass
class BagScan:
    """What the soak asserts of the bag, gathered piece by piece."""

    dt_ns: int
    steady_from_s: float
    counts: dict[str, int] = field(default_factory=dict)
    gaps: dict[str, int] = field(default_factory=dict)  # stamps that do not follow their predecessor
    non_finite: int = 0
    stops: int = 0
    gamma_hat_min: float = math.inf
    gamma_hat_max: float = -math.inf
    peak_error_n: float = 0.0
    steady_samples: int = 0
    square_error_sum: float = 0.0

    def stamps(self, topic: str, stamps_ns: np.ndarray) -> None:
        start = self.counts.get(topic, 0)
        expected = (start + np.arange(stamps_ns.size, dtype=np.int64)) * self.dt_ns
        self.gaps[topic] = self.gaps.get(topic, 0) + int(np.count_nonzero(stamps_ns != expected))
        self.counts[topic] = start + int(stamps_ns.size)

    def state(self, rows: np.ndarray) -> None:
        self.non_finite += int(np.count_nonzero(~np.isfinite(rows)))
        self.stops += int(np.count_nonzero(rows[:, FIELD['stop']] != 0))
        gamma_hat = rows[:, FIELD['gamma_hat_m_per_n']]
        self.gamma_hat_min = min(self.gamma_hat_min, float(gamma_hat.min(initial=math.inf)))
        self.gamma_hat_max = max(self.gamma_hat_max, float(gamma_hat.max(initial=-math.inf)))
        error = rows[rows[:, FIELD['t_s']] >= self.steady_from_s, FIELD['df_n']]
        if error.size:
            self.peak_error_n = max(self.peak_error_n, float(np.max(np.abs(error))))
            self.steady_samples += int(error.size)
            self.square_error_sum += float(np.sum(error * error))


def scan_bag(bag: Bag, dt_ns: int, steady_from_s: float) -> BagScan:
    scan = BagScan(dt_ns, steady_from_s)
    for piece in iter_topic_buffers(bag, RUN_TOPICS, chunks_per_piece=PIECE_CHUNKS):
        if len(piece[WRENCH]):
            scan.stamps(WRENCH, cdr.wrench_stamped(piece[WRENCH])['stamp_ns'])
        if len(piece[JOINTS]):
            scan.stamps(JOINTS, cdr.joint_state(piece[JOINTS])['stamp_ns'])
        if len(piece[CLOCK]):
            scan.stamps(CLOCK, cdr.clock(piece[CLOCK]))
        if len(piece[COMMAND]):  # its echo of the sample is a string label: counted, the state has the stamps
            scan.counts[COMMAND] = scan.counts.get(COMMAND, 0) + len(piece[COMMAND])
        if len(piece[STATE_TOPIC]):
            rows = cdr.controller_state(piece[STATE_TOPIC])
            scan.stamps(STATE_TOPIC, np.round(rows[:, FIELD['stamp_s']] * 1e9).astype(np.int64))
            scan.state(rows)
    return scan


def soak_configs() -> tuple[ControllerConfig, StageConfig, float]:
    """The controller and stage of the soak as the nodes will build them, and the stage's initial force."""
    config = load_controller(CONTROLLER_FILES, overrides={'controller': 'ttca', **REFERENCE})
    initial_force_n = float(evaluate(config.reference, 0.0)[0][()])  # at rest, pressing with f_d(0)
    return config, load_stage(STAGE_FILES, overrides={'initial_force_n': initial_force_n}), initial_force_n


def offline_error_bound(config: ControllerConfig, stage: StageConfig, steps: int) -> tuple[float, float]:
    """(the offline peak |df| after the warm-up over a short stretch, the bound for the soak) (N)."""
    dt_s = stage.dt_s
    duration_s = min(steps * dt_s, WARM_UP_S + OFFLINE_STEADY_S)
    tr = simulate([stage.scenario(config, duration_s)])
    steady = tr.time_s >= WARM_UP_S
    peak = float(np.max(np.abs(tr.measured_n[0, steady] - tr.desired_n[0, steady])))
    frequencies, _ = config.reference.multisine_components()
    omega = 2 * math.pi * frequencies
    sup_fd_ddot = float(np.sum(abs(config.reference.amplitude_n) / omega.size * omega**2))
    seen_fd_ddot = float(np.max(np.abs(evaluate(config.reference, tr.time_s[steady])[2])))
    return peak, peak * max(1.0, sup_fd_ddot / seen_fd_ddot) * ERROR_MARGIN


@pytest.fixture
def soak_graph(tmp_path: Path) -> Iterator[tuple[Supervisor, Path, ControllerConfig, StageConfig]]:
    config, stage, initial_force_n = soak_configs()
    overlay: dict[str, dict[str, Any]] = {
        STAGE: {'initial_force_n': initial_force_n, 'hold_at_s': SOAK_S},
        CONTROLLER: {'controller': 'ttca', **REFERENCE},
        RECORDER: {'output_dir': str(tmp_path), 'bag_name': 'soak'},
    }
    bag_dir = tmp_path / 'soak'
    try:
        with Supervisor('lockstep', tmp_path / 'logs', overlay=overlay, composed=not PROCESSES) as graph:
            yield graph, bag_dir, config, stage
    finally:
        shutil.rmtree(bag_dir, ignore_errors=True)  # several GB for the hour: not left to pytest's retention


@pytest.mark.slow
@pytest.mark.timeout(3 * SOAK_S + 600)  # at worst most of an hour per simulated hour, and the start
def test_an_hour_of_ttca_on_a_random_multisine_stays_bounded_complete_and_flat_in_memory(
    soak_graph: tuple[Supervisor, Path, ControllerConfig, StageConfig],
) -> None:
    graph, bag_dir, config, stage = soak_graph
    dt_ns = round(stage.dt_s * 1e9)
    steps = round(SOAK_S / stage.dt_s)
    offline_peak_n, bound_n = offline_error_bound(config, stage, steps)
    print(
        f'\nsoak: {SOAK_S:g} s simulated ({steps} samples), {"processes" if PROCESSES else "composed"}; '
        f'offline peak |df| after {WARM_UP_S:g} s: {offline_peak_n * 1e3:.4f} mN, bound {bound_n * 1e3:.4f} mN',
        flush=True,
    )

    wall_start = time.monotonic()
    graph.start()
    pids = {s.spec.name: s.process.pid for s in graph.started}
    every = round(CHECK_EVERY_S / stage.dt_s)
    warm_up = round(WARM_UP_S / stage.dt_s)
    checkpoints = sorted({*range(every, steps, every), warm_up, steps})
    rss_start: dict[str, int] = {}
    rss_end: dict[str, int] = {}
    rss_peak: dict[str, int] = dict.fromkeys(pids, 0)
    for target in checkpoints:
        graph.wait_for_messages(STATE_TOPIC, target, timeout_s=STALL_TIMEOUT_S)
        rss = {name: rss_kb(pid) for name, pid in pids.items()}
        rss_peak = {name: max(rss_peak[name], kb) for name, kb in rss.items()}
        if target == warm_up:
            rss_start = rss
        rss_end = rss
        elapsed = time.monotonic() - wall_start
        print(
            f'  {target * stage.dt_s:7.0f} s simulated, {elapsed:7.0f} s wall '
            f'({target * stage.dt_s / elapsed:.2f}x real time), RSS '
            + ', '.join(f'{name} {kb / 1024:.1f} MB' for name, kb in rss.items()),
            flush=True,
        )
    codes = graph.stop()
    wall_s = time.monotonic() - wall_start
    assert all(code == 0 for code in codes), f'exit codes {codes}'

    bag = open_bag(bag_dir)
    bag_bytes = sum(p.stat().st_size for p in bag_dir.iterdir())
    scan = scan_bag(bag, dt_ns, WARM_UP_S)
    rms_n = math.sqrt(scan.square_error_sum / max(scan.steady_samples, 1))
    print(
        f'soak: {wall_s:.0f} s wall for {SOAK_S:g} s simulated; bag {bag_bytes / 1e9:.3f} GB, '
        f'{bag.message_count} messages: '
        + ', '.join(f'{t} {c}' for t, c in sorted((t, i.count) for t, i in bag.topics.items()))
    )
    print(
        f'soak: peak |df| after {WARM_UP_S:g} s {scan.peak_error_n * 1e3:.4f} mN (bound {bound_n * 1e3:.4f}), '
        f'RMS {rms_n * 1e3:.4f} mN; gamma_hat in [{scan.gamma_hat_min:.6g}, {scan.gamma_hat_max:.6g}] m/N '
        f'(bounds [{config.law.gamma_min:g}, {config.law.gamma_max:g}], true {1 / stage.plant.stiffness_n_per_m:.6g})'
    )
    for name in pids:
        print(
            f'soak: RSS {name}: {rss_start[name] / 1024:.1f} MB at {WARM_UP_S:g} s, {rss_end[name] / 1024:.1f} MB '
            f'at the end ({(rss_end[name] - rss_start[name]) / 1024:+.1f} MB), peak {rss_peak[name] / 1024:.1f} MB'
        )

    for topic in RUN_TOPICS:
        assert bag.topics[topic].count == steps, f'{topic}: {bag.topics[topic].count} of {steps} samples in the bag'
        assert scan.counts[topic] == steps, f'{topic}: {scan.counts[topic]} of {steps} messages read back'
        assert scan.gaps.get(topic, 0) == 0, f'{topic}: {scan.gaps[topic]} stamps out of sequence'
    assert scan.non_finite == 0, f'{scan.non_finite} non-finite values in the controller state'
    assert scan.stops == 0, f'{scan.stops} samples in a safe stop'
    assert config.law.gamma_min <= scan.gamma_hat_min <= scan.gamma_hat_max <= config.law.gamma_max
    assert scan.peak_error_n <= bound_n, f'peak |df| {scan.peak_error_n:.6g} N above the bound {bound_n:.6g} N'
    for name in pids:
        growth = rss_end[name] - rss_start[name]
        assert growth <= max(RSS_GROWTH_LIMIT_KB, 0.1 * rss_start[name]), (
            f'{name}: RSS grew {growth / 1024:.1f} MB from {rss_start[name] / 1024:.1f} MB'
        )
