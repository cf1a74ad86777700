"""An arm experiment through both backends: config/experiments/arm_interfaces.yaml (TTCA alone,
shortened, two of its interfaces) through the lockstep graph of sim_arm, the controller and the recorder (one bag per
interface), and through the arm's offline twin - the same metrics from each - and its report
from the bags, figures included (a metric against the interfaces, a swept text value)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from conftest import REPO

BIN = Path(sys.prefix) / 'bin'
# joint_positions' graph is the twin's bit for bit (test_arm_twin.py) and is the arm demo's (test_arm_control.py).
CASES = (
    'arm_interfaces',
    '--duration',
    '4',
    '--sweep',
    'outer_force_controller.controller=ttca',
    '--sweep',
    'sim_arm.servo_interface=joint_velocities,twist',
)
ARGS = (*CASES, '--json')


def run(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [str(BIN / 'force_experiment'), *args], capture_output=True, text=True, timeout=900, cwd=REPO, check=False
    )


def test_the_arm_experiment_gives_the_same_metrics_through_the_graph_and_offline(tmp_path: Path) -> None:
    graph = run('run', *ARGS, '--backend', 'ros', '--out', str(tmp_path / 'bags'), '--jobs', '2')
    assert graph.returncode == 0, graph.stderr[-3000:]
    offline = run('run', *ARGS, '--backend', 'offline')
    assert offline.returncode == 0, offline.stderr[-3000:]
    bags = sorted(p.name for p in (tmp_path / 'bags' / 'arm_interfaces').iterdir() if not p.name.startswith('.'))
    assert bags == ['ttca_via_joint_velocities', 'ttca_via_twist']
    from_graph, from_twin = json.loads(graph.stdout), json.loads(offline.stdout)
    for ours, theirs in zip(from_graph['cases'], from_twin['cases'], strict=True):
        assert ours['case'] == theirs['case']
        for metric in ('peak_error_pct', 'rms_error_pct', 'gamma_hat_steady_mean', 'samples'):
            assert ours[metric] is not None and ours[metric] == pytest.approx(theirs[metric], rel=1e-9), (ours, theirs)

    report = run('report', *CASES, '--bags', str(tmp_path / 'bags'), '--out', str(tmp_path / 'report'))
    assert report.returncode == 0, report.stderr[-3000:]
    text = (tmp_path / 'report' / 'report.md').read_text(encoding='utf-8')
    assert 'sim_arm in lockstep' in text and 'TTC and TTCA beat SPR' in text
    for figure in ('arm_interfaces_1_overlay.png', 'arm_interfaces_2_metric_vs.png'):
        assert (tmp_path / 'report' / figure).stat().st_size > 10_000
