"""DESIGN.md section 8 reproduced offline with the calibrated stage (config/jhu_stage.yaml).

The paper's figures live in one place: the claims of the experiment files (``paper:``). The
stage is calibrated to the paper's inner-loop and sensor figures only, so the outer-loop
results are predictions: each claim states the band a model, not a fit, can honestly meet,
and its text says why where the model differs from the paper (e.g. SPR at 0.5 Hz is 7.2 % by
the model's exact-tracking value, against the paper's ~10 %; TTC there is far below the
paper's ~2.5 %, as the model has no structural modes). This runs every experiment that
carries a paper figure through the offline backend and checks each of its claims with the
same ``evaluate`` the report uses: one test per claim (the model's band, a regression check),
and regenerates the claims tables of doc/experiments.md from that run, which say what the paper
comparison is. Run this file directly to rewrite them:
    PYTHONPATH=.:src/sim_stage/test .venv/bin/python src/sim_stage/test/test_paper_results.py
"""

from __future__ import annotations

from functools import cache

import pytest

from conftest import CONFIG, REPO, GeneratedDoc, generated_section
from force_control_bags.analysis import run_metrics
from sim_stage.experiments.claims import Verdict, evaluate
from sim_stage.experiments.offline_backend import run_offline
from sim_stage.experiments.spec import available, load_experiment
from sim_stage.experiments.tables import markdown_claims

EXPERIMENTS_DOC = REPO / 'doc' / 'experiments.md'

PAPER_EXPERIMENTS = [
    name for name in available(CONFIG) if any('paper' in claim for claim in load_experiment(name, CONFIG).claims)
]
CLAIMS = [(name, str(claim['text'])) for name in PAPER_EXPERIMENTS for claim in load_experiment(name, CONFIG).claims]


@cache
def verdicts(name: str) -> dict[str, Verdict]:
    """Every claim's verdict for experiment ``name``, run offline once per test session."""
    experiment = load_experiment(name, CONFIG)
    cases, runs, _ = run_offline(experiment)
    return {v.text: v for v in evaluate(experiment, cases, [run_metrics(run) for run in runs])}


def test_the_sine_test_and_the_step_experiment_carry_the_papers_figures() -> None:
    assert {'sine_sweep', 'step_gains'} <= set(PAPER_EXPERIMENTS)
    assert len({text for _, text in CLAIMS}) == len(CLAIMS)  # the text names a claim: no two alike


@pytest.mark.parametrize(('experiment', 'text'), CLAIMS, ids=[f'{name}: {text}' for name, text in CLAIMS])
def test_the_claim_holds_in_our_model(experiment: str, text: str) -> None:
    verdict = verdicts(experiment)[text]
    assert verdict.holds is True, verdict.sentence()


def render(text: str) -> str:
    """``text`` (doc/experiments.md) with each claims table made anew from an offline run."""
    for name in PAPER_EXPERIMENTS:
        table = markdown_claims(list(verdicts(name).values()))
        text = generated_section(text, f'claims:{name}', '/claims', table, 'doc/experiments.md')
    return text


DOC = GeneratedDoc(EXPERIMENTS_DOC, render, 'src/sim_stage/test/test_paper_results.py')


def test_the_documented_claims_tables_are_what_the_code_computes() -> None:
    DOC.check()


def test_a_figure_the_model_misses_is_not_reproduced_even_inside_the_models_band() -> None:
    """The model's band is a regression check: SPR at 0.5 Hz is 7.4 %, inside its 5 ... 15 %
    band, and not the paper's ~10 %."""
    verdict = verdicts('sine_sweep')['SPR is about +-10 % at 0.5 Hz']
    assert verdict.holds is True and verdict.reproduced is False and verdict.status == 'not reproduced'
    assert 'paper ~10 %, ours 7.43 %' in verdict.sentence()


if __name__ == '__main__':
    DOC.write()
