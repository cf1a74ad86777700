"""The arm's experiments offline (config/experiments/arm_*.yaml, the twin of sim_arm): every claim
holds in the model, and doc/experiments.md's arm tables - the claims, and the errors beside the
1-D stage's - are what this run computes. Run this file directly to rewrite them:
    PYTHONPATH=.:src/sim_stage/test .venv/bin/python src/sim_stage/test/test_arm_results.py
"""

from __future__ import annotations

from collections.abc import Mapping
from functools import cache
from typing import Any

import pytest

from conftest import CONFIG, REPO, GeneratedDoc, generated_section
from force_control_bags.analysis import run_metrics
from sim_stage.arm.params import NODE_NAME as ARM
from sim_stage.experiments.claims import Verdict, evaluate
from sim_stage.experiments.offline_backend import run_offline
from sim_stage.experiments.spec import available, load_experiment
from sim_stage.experiments.tables import markdown_claims

EXPERIMENTS_DOC = REPO / 'doc' / 'experiments.md'
ARM_EXPERIMENTS = [name for name in available(CONFIG) if load_experiment(name, CONFIG).simulator == ARM]
CLAIMS = [(name, str(claim['text'])) for name in ARM_EXPERIMENTS for claim in load_experiment(name, CONFIG).claims]
# The table beside the stage's: (heading, experiment, the interface swept, or None for the file's one).
COLUMNS = (
    ('1-D stage: velocity', 'command_interfaces', 'velocity'),
    ('position', 'command_interfaces', 'position'),
    ('twist', 'command_interfaces', 'twist'),
    ('arm on the table: joint_positions', 'arm_interfaces', 'joint_positions'),
    ('joint_velocities', 'arm_interfaces', 'joint_velocities'),
    ('twist', 'arm_interfaces', 'twist'),
    ('arm on the wall: joint_positions', 'arm_wall', 'joint_positions'),
    ('joint_velocities', 'arm_wall', 'joint_velocities'),
    ('twist', 'arm_wall', 'twist'),
    ('arm after an approach: joint_positions', 'arm_approach', None),
)


@cache
def results(name: str) -> tuple[dict[str, Verdict], tuple[Mapping[str, Any], ...]]:
    """Experiment ``name`` run offline once per test session: its verdicts by claim, and each
    case's axis values with its metrics."""
    experiment = load_experiment(name, CONFIG)
    cases, runs, _ = run_offline(experiment)
    metrics = [run_metrics(run) for run in runs]
    verdicts = {v.text: v for v in evaluate(experiment, cases, metrics)}
    return verdicts, tuple({**case.coords, **m} for case, m in zip(cases, metrics, strict=True))


def test_the_arm_experiments_are_the_table_the_wall_the_approach_and_the_compliance() -> None:
    assert {'arm_interfaces', 'arm_wall', 'arm_approach', 'arm_compliance'} <= set(ARM_EXPERIMENTS)


@pytest.mark.parametrize(('experiment', 'text'), CLAIMS, ids=[f'{name}: {text}' for name, text in CLAIMS])
def test_the_arm_claim_holds_in_our_model(experiment: str, text: str) -> None:
    verdict = results(experiment)[0][text]
    assert verdict.holds is True, verdict.sentence()


def test_on_the_stage_the_compliance_the_law_meets_is_the_ground_truths() -> None:
    """The metric the arm's claims rest on, where the answer is known: on the 1-D stage the law's
    motion meets the surface alone, 1/86.9 m/N by the stage's ground truth."""
    rows = results('command_interfaces')[1]
    assert len(rows) == 9
    for row in rows:
        assert row['seen_compliance_m_per_n'] == pytest.approx(row['true_compliance_m_per_n'], rel=0.005), row


def beside_the_stage() -> str:
    """RMS and peak error (% of the sine's amplitude) per law, the 1-D stage's beside the arm's."""
    lines = [
        '| law | ' + ' | '.join(heading for heading, _, _ in COLUMNS) + ' |',
        '|---|' + '---|' * len(COLUMNS),
    ]
    for law in ('spr', 'ttc', 'ttca'):
        cells = []
        for _, name, via in COLUMNS:
            (row,) = (r for r in results(name)[1] if r['controller'] == law and via in (None, r.get('via')))
            cells.append(f'{row["rms_error_pct"]:.2f} / {row["peak_error_pct"]:.1f}')
        lines.append(f'| {law.upper()} | ' + ' | '.join(cells) + ' |')
    return '\n'.join(lines)


def render(text: str) -> str:
    """``text`` (doc/experiments.md) with the arm's tables made anew from an offline run."""
    for name in ARM_EXPERIMENTS:
        table = markdown_claims(list(results(name)[0].values()))
        text = generated_section(text, f'claims:{name}', '/claims', table, 'doc/experiments.md')
    return generated_section(text, 'arm_beside_stage', '/arm_beside_stage', beside_the_stage(), 'doc/experiments.md')


DOC = GeneratedDoc(EXPERIMENTS_DOC, render, 'src/sim_stage/test/test_arm_results.py')


def test_the_documented_arm_tables_are_what_the_code_computes() -> None:
    DOC.check()


if __name__ == '__main__':
    DOC.write()
