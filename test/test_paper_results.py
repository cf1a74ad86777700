"""DESIGN.md section 8 reproduced offline with the calibrated stage (config/jhu_stage.yaml).

The stage is calibrated to the paper's inner-loop and sensor figures only, so these are
predictions. Each test states what the paper reported and allows what a model, not a fit,
can honestly claim; where the model differs from the paper the docstring says so.
"""

from __future__ import annotations

import math

import pytest

from conftest import CONFIG
from force_control.core.laws import LawParams
from force_control.core.metrics import StepMetrics, step_metrics
from force_control.core.reference import ReferenceParams
from sim_stage.experiments.cli import sweep_rows
from sim_stage.experiments.paper import STEP_GAINS
from sim_stage.offline import Scenario, simulate
from sim_stage.params import load_stage

FILES = [CONFIG / 'jhu_stage.yaml', CONFIG / 'sine_test.yaml']
FREQUENCIES = [0.25, 0.5, 1.0, 1.5, 2.0, 2.5, 3.0]


@pytest.fixture(scope='module')
def sweep() -> dict[tuple[str, float], float]:
    rows = sweep_rows(FILES, ['spr', 'ttc', 'ttca'], FREQUENCIES, 20.0)
    return {(str(r['controller']), float(r['frequency_hz'])): float(r['peak_error_pct']) for r in rows}  # type: ignore[arg-type]


def test_spr_at_3_hz_is_about_45_percent(sweep: dict[tuple[str, float], float]) -> None:
    """Paper: SPR grows to about +-45 % at 3 Hz."""
    assert sweep[('spr', 3.0)] == pytest.approx(45.0, abs=5.0)


@pytest.mark.parametrize('controller', ['ttc', 'ttca'])
def test_ttc_and_ttca_stay_within_about_10_percent_at_3_hz(
    sweep: dict[tuple[str, float], float], controller: str
) -> None:
    """Paper: TTC and TTCA stay within about +-10 % up to 3 Hz."""
    assert sweep[(controller, 3.0)] == pytest.approx(10.0, abs=3.0)


def test_at_half_a_hertz_spr_is_about_10_percent_and_at_least_3x_ttc(
    sweep: dict[tuple[str, float], float],
) -> None:
    """Paper: at 0.5 Hz SPR about +-10 %, TTC about +-2.5 %, TTCA below +-2 %.

    The model predicts SPR near the exact-tracking value w/sqrt(w^2 + (k k_f)^2) = 7.2 %, and
    TTC/TTCA well below the paper's 2.5 %: the model has none of the paper's unmodelled
    disturbances (structural modes, a not quite linear spring), so it is optimistic there.
    """
    assert 5.0 <= sweep[('spr', 0.5)] <= 15.0
    assert sweep[('spr', 0.5)] >= 3.0 * sweep[('ttc', 0.5)]
    assert sweep[('ttc', 0.5)] <= 2.5
    assert sweep[('ttca', 0.5)] < 2.0


@pytest.mark.parametrize('frequency', FREQUENCIES)
def test_ttc_and_ttca_beat_spr_at_every_frequency(sweep: dict[tuple[str, float], float], frequency: float) -> None:
    assert sweep[('ttc', frequency)] < sweep[('spr', frequency)]
    assert sweep[('ttca', frequency)] < sweep[('spr', frequency)]


def test_spr_error_grows_with_frequency(sweep: dict[tuple[str, float], float]) -> None:
    errors = [sweep[('spr', f)] for f in FREQUENCIES]
    assert errors == sorted(errors)


@pytest.fixture(scope='module')
def steps() -> dict[float, StepMetrics]:
    stage = load_stage([CONFIG / 'jhu_stage.yaml'])
    ref = ReferenceParams(type='step', offset_n=0.0, amplitude_n=0.5, start_time_s=0.5)
    scenarios = [
        Scenario(
            law=LawParams(controller='spr', k_f=k_f),
            reference=ref,
            plant=stage.plant,
            sensor=stage.sensor,
            duration_s=5.0,
            dt_s=stage.dt_s,
        )
        for k_f in STEP_GAINS
    ]
    tr = simulate(scenarios)
    return {k_f: step_metrics(tr.time_s, tr.measured_n[i], ref) for i, k_f in enumerate(STEP_GAINS)}


def test_step_responses_are_first_order_with_time_constant_1_over_k_k_f(steps: dict[float, StepMetrics]) -> None:
    """Paper: 0.5 N steps at k_f 0.025 ... 0.5 are first-order responses, tau close to 1/(k k_f).

    The inner loop adds its own lag m/k_v = 14 ms, so tau is close to 1/(k k_f) while that
    is much longer than 14 ms (k_f <= 0.2, within 10 %); at k_f = 0.5 (23 ms) the two lags
    are comparable and the response is a little slower and overshoots (the paper's "small
    initial oscillation", which it puts down to torque-velocity saturation).
    """
    k = 86.9
    for k_f in STEP_GAINS:
        metrics = steps[k_f]
        if k_f <= 0.2:
            assert metrics.time_constant_s == pytest.approx(1 / (k * k_f), rel=0.1)
            assert metrics.overshoot_pct < 1.0
    taus = [steps[k_f].time_constant_s for k_f in STEP_GAINS]
    assert taus == sorted(taus, reverse=True)  # faster with k_f
    assert steps[0.5].overshoot_pct > 1.0


def test_step_steady_error_at_k_f_0_5_is_below_0_3_percent(steps: dict[float, StepMetrics]) -> None:
    """Paper: steady-state force error below 0.3 % at k_f = 0.5."""
    assert steps[0.5].steady_error_pct < 0.3
    assert math.isfinite(steps[0.5].settling_time_s)
