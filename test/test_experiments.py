"""Named experiments: the files load, their cases are right, the claims are checked honestly (offline)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from conftest import CONFIG, REPO
from force_control.bags.analysis import run_metrics
from sim_stage.experiments.spec import ExperimentError, available, evaluate, load_experiment, run_offline

SCRIPT = Path(sys.prefix) / 'bin' / 'force_experiment'
REQUIRED = {
    'step_gains',
    'sine_sweep',
    'force_gain',
    'adaptive_gain',
    'wrong_compliance',
    'contact_transition',
    'compliance_change',
}


def test_the_paper_experiments_are_there_and_every_case_is_a_valid_configuration() -> None:
    assert REQUIRED <= set(available(CONFIG))
    for name in available(CONFIG):
        experiment = load_experiment(name, CONFIG)  # validates every case's stage and controller
        cases = experiment.cases()
        assert len({c.name for c in cases}) == len(cases)
    sweep = load_experiment('sine_sweep', CONFIG)
    assert [c.name for c in sweep.cases()][:3] == ['spr_f0.25', 'spr_f0.5', 'spr_f1']
    assert len(sweep.cases()) == 21
    stage, controller = sweep.configs(sweep.cases()[-1])
    assert controller.law.controller == 'ttca' and controller.reference.frequency_hz == 3.0
    assert controller.law.k_f == 0.5 and controller.law.alpha == 1.0
    assert stage.plant.stiffness_n_per_m == 86.9


def test_sine_sweep_reproduces_section_8_offline_except_where_the_model_is_better() -> None:
    experiment = load_experiment('sine_sweep', CONFIG)
    cases, runs = run_offline(experiment)
    verdicts = {v.text: v for v in evaluate(experiment, cases, [run_metrics(r) for r in runs])}
    for text in (
        'TTC and TTCA beat SPR at every frequency',
        "SPR's error grows with frequency",
        'SPR reaches about +-45 % at 3 Hz',
        'TTC and TTCA stay within about +-10 % at 3 Hz',
        "At 0.5 Hz SPR's error is at least 3x TTC's",
        'TTCA is below +-2 % at 0.5 Hz',
    ):
        assert verdicts[text].holds, verdicts[text].sentence()
    # Honest mismatch (README, issue note): the model has no structural modes, so TTC at 0.5 Hz is
    # 0.53 %, well below the paper's ~2.5 %; the report must say so rather than hide it.
    assert verdicts['TTC is about +-2.5 % at 0.5 Hz'].holds is False


def test_a_user_experiment_needs_only_a_yaml_file(tmp_path: Path) -> None:
    path = tmp_path / 'my_gains.yaml'
    path.write_text(
        yaml.safe_dump(
            {
                'description': 'TTC at 2 Hz for three gains',
                'duration_s': 6.0,
                'params_files': ['jhu_stage.yaml', 'sine_test.yaml'],
                'outer_force_controller': {'controller': 'ttc', 'reference.frequency_hz': 2.0},
                'sweep': [{'param': 'outer_force_controller.k_f', 'label': 'kf', 'values': [0.1, 0.3, 0.5]}],
                'claims': [{'kind': 'decreasing', 'metric': 'peak_error_pct', 'across': 'k_f', 'text': 'gain helps'}],
            }
        )
    )
    result = subprocess.run(
        [str(SCRIPT), 'run', str(path), '--json'], capture_output=True, text=True, timeout=300, cwd=REPO, check=False
    )
    assert result.returncode == 0, result.stderr
    cases = json.loads(result.stdout)['cases']
    assert [c['case'] for c in cases] == ['kf0.1', 'kf0.3', 'kf0.5']
    errors = [c['peak_error_pct'] for c in cases]
    assert errors == sorted(errors, reverse=True)


@pytest.mark.parametrize(
    ('document', 'message'),
    [
        ({'duration_s': 5, 'sweeps': []}, "unknown key(s) 'sweeps'"),
        ({'duration_s': -1}, 'duration_s = -1: expected seconds in (0, 100000]'),
        ({'params_files': ['nope.yaml']}, "params file 'nope.yaml' not found"),
        (
            {'params_files': [{'jhu_stage.yaml': None}]},
            "params_files entry {'jhu_stage.yaml': None}: expected the name",
        ),
        ({'params_files': ['x' * 300]}, f"params file '{'x' * 300}': File name too long"),
        ({'sweep': [{'param': 'planner.k_f', 'values': [1]}]}, "sweep[0].param = 'planner.k_f'"),
        (
            {'sweep': [{'param': 'outer_force_controller.k_f', 'values': []}]},
            'sweep[0].values: expected a non-empty list',
        ),
        (
            {'sweep': [{'param': 'outer_force_controller.k_f', 'label': 'kf', 'values': [0.5, -1.0]}]},
            "case kf-1: outer_force_controller parameters: parameter 'k_f' = -1.0 is out of range",
        ),
        ({'claims': [{'kind': 'roughly'}]}, "claim kind 'roughly'"),
    ],
)
def test_a_bad_experiment_file_says_what_is_wrong_before_anything_runs(
    tmp_path: Path,
    document: dict[str, object],
    message: str,
) -> None:
    path = tmp_path / 'bad.yaml'
    path.write_text(yaml.safe_dump(document))
    with pytest.raises(ExperimentError) as error:
        load_experiment(str(path), CONFIG)
    assert message in str(error.value)
    result = subprocess.run(
        [str(SCRIPT), 'run', str(path)], capture_output=True, text=True, timeout=120, cwd=REPO, check=False
    )
    assert result.returncode == 2 and result.stdout == ''
    assert len(result.stderr.strip().splitlines()) == 1 and message in result.stderr


def test_an_unknown_experiment_lists_the_known_ones() -> None:
    result = subprocess.run(
        [str(SCRIPT), 'run', 'sine_swep'], capture_output=True, text=True, timeout=120, cwd=REPO, check=False
    )
    assert result.returncode == 2
    assert "no experiment 'sine_swep'" in result.stderr and 'sine_sweep' in result.stderr
