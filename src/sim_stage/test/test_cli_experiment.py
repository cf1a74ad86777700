"""force_experiment end to end: the installed console script in a real process."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from conftest import CONFIG, REPO

SCRIPT = Path(sys.prefix) / 'bin' / 'force_experiment'
FILES = ['--params-file', str(CONFIG / 'jhu_stage.yaml'), '--params-file', str(CONFIG / 'sine_test.yaml')]


def run(*args: str, timeout: float = 120) -> subprocess.CompletedProcess[str]:
    return subprocess.run([str(SCRIPT), *args], capture_output=True, text=True, timeout=timeout, cwd=REPO, check=False)


def test_sweep_json_has_one_row_per_case_with_the_documented_keys() -> None:
    result = run(
        'sweep',
        '--backend',
        'offline',
        '--controllers',
        'spr,ttca',
        '--frequencies',
        '0.5,3',
        '--duration',
        '8',
        '--json',
        *FILES,
    )
    assert result.returncode == 0, result.stderr
    rows = json.loads(result.stdout)['rows']
    assert [(r['controller'], r['frequency_hz']) for r in rows] == [
        ('spr', 0.5),
        ('spr', 3.0),
        ('ttca', 0.5),
        ('ttca', 3.0),
    ]
    for row in rows:
        assert {'controller', 'frequency_hz', 'peak_error_pct', 'rms_error_pct', 'gamma_hat_steady_mean'} <= set(row)
        assert 0 < row['rms_error_pct'] < row['peak_error_pct']
    assert rows[1]['peak_error_pct'] > rows[3]['peak_error_pct']


def test_sweep_table_shows_the_paper_beside_the_model() -> None:
    result = run('sweep', '--frequencies', '0.5', '--duration', '6', *FILES)
    assert result.returncode == 0, result.stderr
    lines = result.stdout.splitlines()
    header = next(i for i, line in enumerate(lines) if line.startswith('controller'))
    assert lines[header].split() == ['controller', 'f', '(Hz)', 'peak', '%', 'rms', '%', 'gamma_hat', 'paper']
    assert lines[0].startswith('Sine test, f_d(t) = 0.3 + 0.2 sin(2 pi f t) N, k_f = 0.5')
    spr = next(line for line in lines if line.startswith('spr'))
    assert spr.endswith('~10 %')
    assert 'simulated 6.0/6.0 s of 3 cases' in result.stderr


def test_sweep_is_the_sine_sweep_experiment_through_the_one_offline_path() -> None:
    """`sweep` over the sine test's params files gives exactly what `run sine_sweep` gives."""
    swept = run('sweep', '--controllers', 'ttc', '--frequencies', '0.5,3', '--duration', '8', '--json', *FILES)
    ran = run('run', 'sine_sweep', '--duration', '8', '--json')
    assert swept.returncode == 0 and ran.returncode == 0, swept.stderr + ran.stderr
    cases = {c['case']: c for c in json.loads(ran.stdout)['cases']}
    for row in json.loads(swept.stdout)['rows']:
        case = cases[f'ttc_f{row["frequency_hz"]:g}']
        for key in ('peak_error_pct', 'rms_error_pct', 'gamma_hat_steady_mean', 'window_start_s'):
            assert row[key] == case[key], key


def test_sweep_without_params_files_runs_on_the_sine_tests_own_the_calibrated_stage() -> None:
    """The controller's defaults assume no environment (gamma 0, TTC = SPR); the sweep simulates
    the calibrated stage, so with no --params-file it takes sine_sweep's files and says so."""
    sine = ['sweep', '--controllers', 'spr,ttc', '--frequencies', '0.5', '--duration', '8']
    bare, named = run(*sine, '--json'), run(*sine, '--json', *FILES)
    assert bare.returncode == 0 and named.returncode == 0, bare.stderr + named.stderr
    default = json.loads(bare.stdout)
    assert [Path(f).name for f in default['params_files']] == ['jhu_stage.yaml', 'sine_test.yaml']
    assert default['rows'] == json.loads(named.stdout)['rows']
    spr, ttc = default['rows']
    assert ttc['gamma_hat_steady_mean'] == pytest.approx(1 / 86.9, rel=1e-3)
    assert ttc['peak_error_pct'] < spr['peak_error_pct'] / 3
    table = run(*sine)
    assert table.returncode == 0, table.stderr
    header = table.stdout.splitlines()[0]
    assert 'gamma = 0.01151' in header and header.endswith('params files: jhu_stage.yaml, sine_test.yaml.')


def test_a_params_file_of_the_users_replaces_the_default_and_the_header_names_it(tmp_path: Path) -> None:
    mine = tmp_path / 'mine.yaml'
    mine.write_text('outer_force_controller:\n  ros__parameters:\n    k_f: 0.3\n', encoding='utf-8')
    sine = ['sweep', '--controllers', 'ttc', '--frequencies', '0.5', '--duration', '8']
    alone = run(*sine, '--params-file', str(mine))
    assert alone.returncode == 0, alone.stderr
    header = alone.stdout.splitlines()[0]
    # Replaced, not overlaid: the user's k_f on the graph's files alone (which tell the controller
    # the calibrated stage's gamma: graph.yaml), and the header says whose files they were.
    assert 'k_f = 0.3' in header and 'gamma = 0.01151,' in header
    assert header.endswith(f'params files: {mine}.')
    overlaid = run(*sine, '--json', *FILES, '--params-file', str(mine))  # the documented way to overlay
    assert overlaid.returncode == 0, overlaid.stderr
    files = [Path(f).name for f in json.loads(overlaid.stdout)['params_files']]
    assert files == ['jhu_stage.yaml', 'sine_test.yaml', 'mine.yaml']


def test_run_names_the_experiments_params_files_in_its_header_and_json() -> None:
    table = run('run', 'step_gains', '--duration', '2')
    assert table.returncode == 0, table.stderr
    assert table.stdout.splitlines()[0].endswith('(offline, 2 s per case; params files: jhu_stage.yaml)')
    result = run('run', 'sine_sweep', '--duration', '8', '--json', '--sweep', 'outer_force_controller.controller=ttc')
    assert result.returncode == 0, result.stderr
    assert [Path(f).name for f in json.loads(result.stdout)['params_files']] == ['jhu_stage.yaml', 'sine_test.yaml']


def test_sweep_defaults_to_all_controllers_and_the_paper_frequencies() -> None:
    result = run('sweep', '--duration', '8', '--json')
    rows = json.loads(result.stdout)['rows']
    assert len(rows) == 21
    assert sorted({r['frequency_hz'] for r in rows}) == [0.25, 0.5, 1.0, 1.5, 2.0, 2.5, 3.0]


@pytest.mark.parametrize(
    ('args', 'message'),
    [
        (['--controllers', 'spr,pid'], "--controllers 'spr,pid': expected a comma-separated list of spr, ttc, ttca"),
        (['--frequencies', '0.5,-1'], "--frequencies '0.5,-1': expected comma-separated frequencies in (0, 500] Hz"),
        (['--frequencies', 'fast'], "--frequencies 'fast'"),
        (['--duration', '0'], '--duration 0.0: expected seconds in (0, 100000]'),
        (['--duration', '0.5'], 'no whole 4 s period fits'),
        (['--params-file', 'nope.yaml'], 'nope.yaml: cannot read params file'),
    ],
)
def test_bad_input_is_one_line_on_stderr_exit_2_and_nothing_on_stdout(args: list[str], message: str) -> None:
    result = run('sweep', '--frequencies', '0.25', *args) if '--frequencies' not in args else run('sweep', *args)
    assert result.returncode == 2
    assert result.stdout == ''
    assert len(result.stderr.strip().splitlines()) == 1, result.stderr
    assert message in result.stderr
    assert 'Traceback' not in result.stderr


def test_bad_params_file_names_the_key_and_range(tmp_path: Path) -> None:
    bad = tmp_path / 'bad.yaml'
    bad.write_text('outer_force_controller:\n  ros__parameters:\n    k_f: -1.0\n', encoding='utf-8')
    result = run('sweep', '--params-file', str(bad))
    assert result.returncode == 2
    assert "'k_f' = -1.0 is out of range: expected a finite number in [1e-09, 100]" in result.stderr
    assert result.stdout == ''


def test_calibrate_prints_every_figure_and_exits_0_on_the_calibrated_stage() -> None:
    result = run('calibrate', '--params-file', str(CONFIG / 'jhu_stage.yaml'))
    assert result.returncode == 0, result.stdout + result.stderr
    assert 'servo velocity error at 2 Hz' in result.stdout
    assert ' NO ' not in result.stdout


def test_help_explains_the_sub_commands() -> None:
    result = run('--help')
    assert result.returncode == 0
    assert 'sweep' in result.stdout and 'calibrate' in result.stdout
    sweep_help = run('sweep', '--help').stdout
    assert '--params-file' in sweep_help and 'steady window' in sweep_help


def test_a_task_experiment_through_the_graph_gives_the_twins_figures_and_draws_them(tmp_path: Path) -> None:
    """arm_tilt's tracking TTCA case, a 20 mm line: sim_arm, the controller, pose_path and the
    recorder as processes in lockstep, the figures along the path from the bag (the path
    replayed on its samples, the normal estimate from its topic), are the offline twin's to the
    digit, --plots draws the case from the bag, and the report takes the figures from it too."""
    case = (
        'arm_tilt', '--duration', '3.5', '--sweep', 'outer_force_controller.normal.tracking=true',
        '--sweep', 'outer_force_controller.controller=ttca', '--sweep', 'pose_path.path.length_m=0.02',
    )  # fmt: skip
    offline = run('run', *case, '--json', timeout=600)
    assert offline.returncode == 0, offline.stderr[-3000:]
    graph = run('run', *case, '--json', '--backend', 'ros', '--out', str(tmp_path / 'bags'),
                '--plots', str(tmp_path / 'plots'), timeout=900)  # fmt: skip
    assert graph.returncode == 0, graph.stderr[-3000:]
    (twin,) = json.loads(offline.stdout)['cases']
    (bag,) = json.loads(graph.stdout)['cases']
    moving = [k for k in twin if k.startswith(('moving_', 'cruise_', 'cross_track_', 'normal_angle_', 'contacts_'))]
    assert {'moving_rms_pct', 'cross_track_max_mm', 'normal_angle_rms_deg', 'contacts_lost'} <= set(moving), twin
    assert twin['moving_samples'] > 500, twin
    assert {k: bag[k] for k in moving} == {k: twin[k] for k in moving}
    drawn = sorted((tmp_path / 'plots').iterdir())
    assert len(drawn) == 1 and drawn[0].stat().st_size > 10_000, drawn
    # The report takes the same figures from the bag, afresh.
    report = run('report', *case, '--bags', str(tmp_path / 'bags'), '--out', str(tmp_path / 'report'), timeout=600)
    assert report.returncode == 0, report.stderr[-3000:]
    text = (tmp_path / 'report' / 'report.md').read_text(encoding='utf-8')
    assert 'outer_force_controller, pose_path, bag_recorder' in text
    rms = f'moving_rms_pct {bag["case"]} {bag["moving_rms_pct"]:.3g};'
    assert rms in text, text


def test_plots_draw_each_task_cases_path_and_an_experiment_without_a_task_is_refused(tmp_path: Path) -> None:
    result = run(
        'run', 'arm_cylinder', '--sweep', 'outer_force_controller.normal.tracking=true', '--duration', '4',
        '--plots', str(tmp_path), timeout=600,
    )  # fmt: skip
    assert result.returncode == 0, result.stderr[-3000:]
    drawn = tmp_path / 'arm_cylinder_trackingTrue.png'
    assert drawn.stat().st_size > 10_000, sorted(tmp_path.iterdir())
    refused = run('run', 'arm_stiffness', '--plots', str(tmp_path / 'none'))
    assert refused.returncode == 2 and '--plots: arm_stiffness has no pose_path task' in refused.stderr, refused.stderr
    assert not (tmp_path / 'none').exists()
