"""DESIGN.md section 8 reproduced offline with the calibrated stage (config/jhu_stage.yaml).

The paper's figures live in one place: the claims of the experiment files (``paper:``). The
stage is calibrated to the paper's inner-loop and sensor figures only, so the outer-loop
results are predictions: each claim states the band a model, not a fit, can honestly meet,
and its text says why where the model differs from the paper (e.g. SPR at 0.5 Hz is 7.2 % by
the model's exact-tracking value, against the paper's ~10 %; TTC there is far below the
paper's ~2.5 %, as the model has no structural modes). This runs every experiment that
carries a paper figure through the offline backend and checks each of its claims with the
same ``evaluate`` the report uses: one test per claim.
"""

from __future__ import annotations

from functools import cache

import pytest

from conftest import CONFIG
from force_control_bags.analysis import run_metrics
from sim_stage.experiments.claims import Verdict, evaluate
from sim_stage.experiments.offline_backend import run_offline
from sim_stage.experiments.spec import available, load_experiment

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
