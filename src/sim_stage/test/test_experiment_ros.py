"""force_experiment through the real node graph: bags per case, agreement with offline, resume, report."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest
import yaml

from conftest import REPO
from force_control_bags.chunks import TopicBuffer, read_topic_buffers
from force_control_bags.reader import open_bag
from force_control_bags.run import STATE_TOPIC

SCRIPT = Path(sys.prefix) / 'bin' / 'force_experiment'
# The lockstep graph reproduces the offline simulator bit for bit (test_graph_processes), so the
# two backends' metrics may differ only by float formatting: nothing at all, in practice.
AGREEMENT_PCT_POINTS = 1e-9
# A parameter from the command line, given to every run of the sweep alike: it reaches the
# graph's nodes and the offline simulator the same way (the two still agree to 1e-9).
OVERRIDES = ('-p', 'sim_stage.stiffness_n_per_m:=120.0')


def short_sweep(directory: Path, frequencies: list[float], duration_s: float) -> Path:
    """sine_sweep as config/experiments has it, shortened: fewer frequencies, shorter cases."""
    document = yaml.safe_load((REPO / 'config' / 'experiments' / 'sine_sweep.yaml').read_text())
    document['duration_s'] = duration_s
    document['sweep'][1]['values'] = frequencies
    path = directory / 'short_sweep.yaml'
    path.write_text(yaml.safe_dump(document))
    return path


def payloads(topic: TopicBuffer) -> list[bytes]:
    return [topic.buffer[a:b].tobytes() for a, b in zip(topic.starts, topic.ends, strict=True)]


def force_experiment(*args: str, timeout: float = 900) -> subprocess.CompletedProcess[str]:
    return subprocess.run([str(SCRIPT), *args], capture_output=True, text=True, timeout=timeout, cwd=REPO, check=False)


def leftover_processes(marker: Path) -> list[str]:
    """Processes still running whose command line mentions ``marker`` (an output directory)."""
    found = []
    for proc in Path('/proc').iterdir():
        if proc.name.isdigit():
            try:
                command = (proc / 'cmdline').read_bytes().replace(b'\0', b' ').decode(errors='replace')
            except OSError:
                continue
            if str(marker) in command:
                found.append(command)
    return found


@pytest.fixture(scope='module')
def swept(tmp_path_factory: pytest.TempPathFactory) -> Iterator[tuple[Path, Path, dict[str, object]]]:
    directory = tmp_path_factory.mktemp('swept')
    experiment = short_sweep(directory, [1.0, 3.0], 2.0)
    out = directory / 'bags'
    series = directory / 'series'
    result = force_experiment(
        'run', str(experiment), '--backend', 'ros', '--out', str(out), '--jobs', '2', '--json', *OVERRIDES,
        '--series', str(series / 'ros'), '--format', 'npz',
    )  # fmt: skip
    assert result.returncode == 0, result.stderr
    assert not leftover_processes(out)
    yield experiment, out, json.loads(result.stdout)


def test_sine_sweep_through_the_graph_agrees_with_offline_and_ranks_the_controllers(
    swept: tuple[Path, Path, dict[str, object]],
) -> None:
    experiment, out, ros = swept
    series = experiment.parent / 'series'
    offline_run = force_experiment(
        'run', str(experiment), '--backend', 'offline', '--json', *OVERRIDES, '--series', str(series / 'offline'),
        '--format', 'npz',
    )  # fmt: skip
    offline = json.loads(offline_run.stdout)
    ros_cases = {c['case']: c for c in ros['cases']}  # type: ignore[attr-defined]
    off_cases = {c['case']: c for c in offline['cases']}
    assert set(ros_cases) == set(off_cases) and len(ros_cases) == 6
    for name, case in ros_cases.items():
        assert Path(case['bag']) == out / 'short_sweep' / name, 'analysed from its own bag'
        assert case['samples'] == 2000
        stage = open_bag(Path(case['bag'])).run_parameters()['sim_stage']
        assert stage['stiffness_n_per_m'] == 120.0, 'the -p value reached the stage'
        metrics = [
            'peak_error_pct',
            'rms_error_pct',
            'gamma_hat_steady_mean',
            # the inner loop: the bag's /joint_states velocity, the offline plant's
            'velocity_reference_peak_m_per_s',
            'velocity_error_peak_pct',
            'velocity_error_rms_pct',
            'force_error_bound_ratio',
            # the stage's ground truth: the bag's /sim_stage/ground_truth, the simulator's own
            'true_peak_error_pct',
            'true_rms_error_pct',
            'gamma_hat_error_pct',
            *(('gamma_hat_ripple_pct', 'gamma_hat_settle_5pct_s') if name.startswith('ttca') else ()),
        ]
        for metric in metrics:
            assert case[metric] == pytest.approx(off_cases[name][metric], abs=AGREEMENT_PCT_POINTS), (name, metric)
        # The time series: the same columns, the same values (force_bag export of the bag, and
        # the offline simulator's), so one script plots either.
        with np.load(series / 'ros' / f'{name}.npz') as ros_series, np.load(series / 'offline' / f'{name}.npz') as off:
            assert ros_series.files == off.files and {'joint_effort_n', 'truth_contact_force_n'} <= set(off.files)
            assert ros_series['stamp_ns'].tolist() == off['stamp_ns'].tolist()
            for column in ros_series.files:
                np.testing.assert_allclose(
                    ros_series[column], off[column], rtol=0, atol=1e-9, err_msg=f'{name} {column}'
                )
    for f in ('1', '3'):
        assert ros_cases[f'spr_f{f}']['peak_error_pct'] > ros_cases[f'ttc_f{f}']['peak_error_pct']
        assert ros_cases[f'spr_f{f}']['peak_error_pct'] > ros_cases[f'ttca_f{f}']['peak_error_pct']
    assert ros_cases['spr_f1']['peak_error_pct'] < ros_cases['spr_f3']['peak_error_pct']


def test_the_composed_graph_records_the_same_bytes_as_one_process_per_node(
    swept: tuple[Path, Path, dict[str, object]],
    tmp_path: Path,
) -> None:
    _, out, _ = swept
    composed = tmp_path / 'composed'
    only_3hz = short_sweep(tmp_path, [3.0], 2.0)
    result = force_experiment(
        'run', str(only_3hz), '--backend', 'ros', '--composed', '--out', str(composed), *OVERRIDES
    )
    assert result.returncode == 0, result.stderr
    assert not leftover_processes(composed)
    for case in ('spr_f3', 'ttc_f3', 'ttca_f3'):
        logs = sorted(p.name for p in (composed / 'short_sweep' / '.logs' / case).glob('*.log'))
        assert logs == ['force_graph.log'], 'one process ran the whole graph'
        ours, theirs = open_bag(composed / 'short_sweep' / case), open_bag(out / 'short_sweep' / case)
        for topic in (
            STATE_TOPIC,
            '/force_torque_sensor_broadcaster/wrench',
            '/joint_states',
            '/velocity_controller/commands',
        ):
            mine, reference = (payloads(read_topic_buffers(bag, [topic])[topic]) for bag in (ours, theirs))
            assert len(mine) == len(reference) >= 2000, (case, topic)
            assert mine == reference, (case, topic)


def test_the_report_is_built_from_the_bags_alone(swept: tuple[Path, Path, dict[str, object]], tmp_path: Path) -> None:
    experiment, out, _ = swept
    # A tampered result beside a bag changes nothing: the report analyses the bags themselves.
    case_file = out / 'short_sweep' / 'spr_f3' / 'case.yaml'
    record = yaml.safe_load(case_file.read_text())
    record['metrics']['peak_error_pct'] = 999.0
    case_file.write_text(yaml.safe_dump(record))
    report = ('report', str(experiment), '--bags', str(out), '--out', str(tmp_path / 'report'))
    refused = force_experiment(*report)
    assert refused.returncode == 2 and 'no finished bag' in refused.stderr, 'the bags were run with another stiffness'
    result = force_experiment(*report, *OVERRIDES)
    assert result.returncode == 0, result.stderr
    text = (tmp_path / 'report' / 'report.md').read_text()
    assert '999' not in text
    assert "| claim | paper | ours | verdict | model's band |" in text, 'the verdicts against the paper'
    assert 'TTC and TTCA beat SPR at every frequency: holds (paper stated: at every frequency' in text
    assert 'Largest disagreement between the node graph and the offline simulator: 0 ' in text
    figures = sorted((tmp_path / 'report').glob('*.png'))
    assert [p.name for p in figures] == [
        'short_sweep_1_time_series.png',
        'short_sweep_2_metric_vs.png',
        'short_sweep_3_inner_loop.png',
    ]
    for figure in figures:
        assert figure.read_bytes()[:8] == b'\x89PNG\r\n\x1a\n' and f'({figure.name})' in text


def test_an_interrupted_run_keeps_finished_cases_and_a_rerun_skips_them(tmp_path: Path) -> None:
    experiment = short_sweep(tmp_path, [1.0], 2.0)  # spr_f1, ttc_f1, ttca_f1
    out = tmp_path / 'bags'
    first = out / 'short_sweep' / 'spr_f1'
    process = subprocess.Popen(
        [str(SCRIPT), 'run', str(experiment), '--backend', 'ros', '--out', str(out)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        cwd=REPO,
        start_new_session=True,
    )
    try:
        deadline = time.monotonic() + 300
        while not (first / 'case.yaml').exists() and time.monotonic() < deadline and process.poll() is None:
            time.sleep(0.2)
        assert (first / 'case.yaml').exists(), process.communicate(timeout=60)
        second = out / 'short_sweep' / 'ttc_f1'
        # Into the second case: its recorder has opened the bag (a started case, not a finished one).
        while not any(second.glob('*.mcap')) and time.monotonic() < deadline and process.poll() is None:
            time.sleep(0.05)
        assert any(second.glob('*.mcap')), 'the second case never started'
        os.kill(process.pid, signal.SIGINT)
        _, stderr = process.communicate(timeout=120)
    finally:
        if process.poll() is None:
            os.killpg(process.pid, signal.SIGKILL)
            process.wait()
    assert process.returncode == 130, stderr
    assert not leftover_processes(out), 'every node it started is stopped'
    assert open_bag(first).topics['/outer_force_controller/state'].count == 2000
    assert not (second / 'case.yaml').exists()
    assert (second / 'metadata.yaml').exists(), 'the interrupted case still leaves a complete bag'
    open_bag(second)
    again = force_experiment('run', str(experiment), '--backend', 'ros', '--out', str(out))
    assert again.returncode == 0, again.stderr
    assert '1 finished case(s) skipped' in again.stderr
    assert '2 case(s) run' in again.stderr
    for case in ('spr_f1', 'ttc_f1', 'ttca_f1'):
        assert open_bag(out / 'short_sweep' / case).topics['/outer_force_controller/state'].count == 2000
