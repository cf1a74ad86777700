"""The metrics of the inner loop and the compliance estimate on signals whose answers are known."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from force_control.config import DEFAULTS
from force_control.core.metrics import (
    SETTLE_BAND,
    AnalysisError,
    estimate_metrics,
    inner_loop_metrics,
    seen_compliance,
    steady_window,
    velocity_error,
)

SINE = replace(DEFAULTS.reference, type='sine', offset_n=0.3, amplitude_n=0.2, frequency_hz=1.0)
T = np.arange(10_000) * 1e-3  # 10 s at 1 kHz: the window is the last 5 whole periods


def test_the_velocity_error_is_the_next_samples_velocity_minus_the_velocity_asked_for() -> None:
    asked = np.array([1.0, 2.0, 3.0, 4.0])
    reached = np.array([0.0, 0.9, 1.8, 2.9])
    error = velocity_error(asked, reached)
    assert error[:-1].tolist() == pytest.approx([-0.1, -0.2, -0.1]) and math.isnan(error[-1])


def test_inner_loop_metrics_of_a_lagging_velocity_and_the_bound_ratio() -> None:
    w = 2 * math.pi
    asked = 0.01 * np.cos(w * T)  # peak 0.01 m/s
    reached = np.empty_like(asked)
    reached[1:] = asked[:-1] + 0.001 * np.sin(w * T[:-1])  # an error of 0.001 sin: 10 % of the peak
    reached[0] = 0.0
    df = 0.0015 * np.sin(w * T)  # peak 1.5 mN
    loop = inner_loop_metrics(T, asked, reached, df, 0.5, SINE)
    assert loop.velocity_reference_peak_m_per_s == pytest.approx(0.01, rel=1e-6)
    assert loop.velocity_error_peak_pct == pytest.approx(10.0, rel=1e-4)
    assert loop.velocity_error_rms_pct == pytest.approx(10.0 / math.sqrt(2), rel=1e-3)
    # M / k_f = 0.001 / 0.5 = 2 mN; the peak force error is 1.5 mN
    assert loop.force_error_bound_ratio == pytest.approx(0.75, rel=1e-4)


def test_inner_loop_metrics_without_any_measured_velocity_say_so() -> None:
    with pytest.raises(AnalysisError, match='no sample of the steady window has a measured velocity'):
        inner_loop_metrics(T, np.ones_like(T), np.full_like(T, np.nan), np.zeros_like(T), 0.5, SINE)


def test_the_estimate_settles_when_its_decay_enters_the_band_of_its_steady_mean() -> None:
    gamma, start, tau = 0.0115, 0.005, 0.5
    ripple = 0.02 * gamma * np.sin(2 * math.pi * 3.0 * T)  # +-2 % at 3 Hz, inside the 5 % band
    g = gamma + (start - gamma) * np.exp(-T / tau) + ripple
    m = estimate_metrics(T, g, SINE)
    window = steady_window(T, SINE)
    assert m.steady_mean_m_per_n == pytest.approx(float(np.mean(g[window])), rel=1e-12)
    assert m.steady_mean_m_per_n == pytest.approx(gamma, rel=2e-3)
    assert m.ripple_pct == pytest.approx(2.0, rel=0.01)
    # |start - gamma| e^{-t/tau} plus the ripple's 2 % leaves the 5 % band for good near
    # t = tau ln(|start - gamma| / (0.03 gamma)) (the worst ripple), and no later than where
    # the decay alone is 5 %: between those two times.
    early = tau * math.log((gamma - start) / ((SETTLE_BAND + 0.02) * gamma))
    late = tau * math.log((gamma - start) / ((SETTLE_BAND - 0.02) * gamma))
    assert early <= m.settle_s <= late


def test_an_estimate_still_outside_the_band_at_the_end_never_settled() -> None:
    g = 0.0115 * (1 + 0.2 * np.sin(2 * math.pi * 1.0 * T))  # +-20 % to the last sample
    g[-1] = 0.0115 * 1.2
    assert estimate_metrics(T, g, SINE).settle_s == math.inf


def test_the_seen_compliance_is_the_slope_of_the_laws_travel_against_the_force() -> None:
    """A law whose velocity is c * df/dt, from a force of 0.3 + 0.2 sin(2 pi t) plus a drift the
    travel does not follow: the fit finds c, whatever the travel's offset; a stopped sample (no
    velocity) adds no travel."""
    w, c = 2 * math.pi, 0.0115
    force = 0.3 + 0.2 * np.sin(w * T)
    velocity = c * 0.2 * w * np.cos(w * (T + 0.5e-3))  # the midpoint rate: the travel is c * force
    assert seen_compliance(T, velocity, force, SINE) == pytest.approx(c, rel=1e-5)
    velocity[:100] = np.nan  # before the window: shifts the travel, not the slope
    assert seen_compliance(T, velocity, force, SINE) == pytest.approx(c, rel=1e-5)
    with pytest.raises(AnalysisError, match='a constant reference does not vary the force'):
        seen_compliance(T, velocity, force, replace(SINE, type='constant'))
    with pytest.raises(AnalysisError, match='the force does not vary over the steady window'):
        seen_compliance(T, velocity, np.full_like(T, 0.3), SINE)
