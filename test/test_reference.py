"""References: values and analytic derivatives agree with finite differences; the secant rate."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from force_control.reference import ReferenceError, ReferenceParams, evaluate, feedforward_rate

SMOOTH_TYPES = ('constant', 'ramp', 'sine', 'chirp', 'min_jerk')


@settings(max_examples=60, deadline=None)
@given(
    kind=st.sampled_from(SMOOTH_TYPES),
    offset=st.floats(-1, 1),
    amplitude=st.floats(-1, 1),
    frequency=st.floats(0.05, 5),
    frequency_end=st.floats(0.05, 5),
    start=st.floats(0, 2),
    duration=st.floats(0.5, 5),
)
def test_analytic_derivatives_match_finite_differences(
    kind: str, offset: float, amplitude: float, frequency: float, frequency_end: float,
    start: float, duration: float,
) -> None:
    ref = ReferenceParams(type=kind, offset_n=offset, amplitude_n=amplitude, frequency_hz=frequency,
                          frequency_end_hz=frequency_end, start_time_s=start, duration_s=duration)
    h = 1e-6
    t = np.linspace(0, start + duration + 2, 2001)
    # Keep away from the kinks (start, start + duration), where one-sided derivatives differ.
    t = t[(np.abs(t - start) > 1e-3) & (np.abs(t - start - duration) > 1e-3)]
    _, df, ddf = evaluate(ref, t)
    f_plus, df_plus, _ = evaluate(ref, t + h)
    f_minus, df_minus, _ = evaluate(ref, t - h)
    scale = abs(amplitude) * (1 + 2 * math.pi * max(frequency, frequency_end)) ** 2
    # Central differences lose about eps |f| / h to round-off (the offset counts too).
    floor = 1e-15 * (abs(offset) + abs(amplitude)) / h + 1e-12
    np.testing.assert_allclose(df, (f_plus - f_minus) / (2 * h), atol=1e-6 * scale + floor)
    np.testing.assert_allclose(ddf, (df_plus - df_minus) / (2 * h), atol=1e-5 * scale + floor * max(scale, 1.0))


def test_sine_is_offset_plus_amplitude_sine_from_the_start_time() -> None:
    ref = ReferenceParams(type='sine', offset_n=0.3, amplitude_n=0.2, frequency_hz=2.0, start_time_s=1.0)
    f, df, _ = evaluate(ref, np.array([0.5, 1.0, 1.125, 1.25]))
    np.testing.assert_allclose(f, [0.3, 0.3, 0.5, 0.3], atol=1e-15)
    assert df[0] == 0.0
    assert df[1] == pytest.approx(0.2 * 4 * math.pi)


def test_step_ramp_and_min_jerk_reach_offset_plus_amplitude() -> None:
    for kind in ('step', 'ramp', 'min_jerk'):
        ref = ReferenceParams(type=kind, offset_n=0.1, amplitude_n=0.5, start_time_s=1.0, duration_s=2.0)
        f, df, _ = evaluate(ref, np.array([0.0, 3.5]))
        np.testing.assert_allclose(f, [0.1, 0.6])
        np.testing.assert_allclose(df, [0.0, 0.0])


def test_min_jerk_starts_and_ends_at_rest_with_zero_acceleration() -> None:
    ref = ReferenceParams(type='min_jerk', offset_n=0.0, amplitude_n=1.0, duration_s=2.0)
    _, df, ddf = evaluate(ref, np.array([0.0, 2.0]))
    np.testing.assert_allclose(df, 0.0, atol=1e-15)
    np.testing.assert_allclose(ddf, 0.0, atol=1e-12)
    f, _, _ = evaluate(ref, np.array([1.0]))
    assert f[0] == pytest.approx(0.5)


def test_chirp_frequency_sweeps_linearly_then_holds() -> None:
    ref = ReferenceParams(type='chirp', offset_n=0.0, amplitude_n=1.0, frequency_hz=1.0,
                          frequency_end_hz=3.0, duration_s=4.0)
    t = np.linspace(0, 8, 800001)
    f, df, _ = evaluate(ref, t)
    # At an upward zero crossing cos(phase) = 1, so fd_dot = A 2 pi f_inst(t).
    crossings = np.nonzero((f[:-1] < 0) & (f[1:] >= 0))[0]
    measured = df[crossings] / (2 * math.pi)
    expected = np.where(t[crossings] < 4, 1 + 0.5 * t[crossings], 3.0)
    np.testing.assert_allclose(measured, expected, rtol=1e-4)
    assert crossings.size > 10


@settings(max_examples=30, deadline=None)
@given(frequency=st.floats(0.1, 5), t0=st.floats(0, 10))
def test_secant_rate_integrates_to_the_exact_increment(frequency: float, t0: float) -> None:
    ref = ReferenceParams(type='sine', offset_n=0.3, amplitude_n=0.2, frequency_hz=frequency)
    dt = 1e-3
    t = t0 + np.arange(100) * dt
    rate = feedforward_rate(ref, t, dt, 'secant')
    f = evaluate(ref, t)[0]
    f_next = evaluate(ref, t + dt)[0]
    np.testing.assert_allclose(f + rate * dt, f_next, atol=1e-14)
    analytic = feedforward_rate(ref, t, dt, 'analytic')
    np.testing.assert_allclose(rate, analytic, atol=0.5 * dt * 0.2 * (2 * math.pi * frequency) ** 2 * 1.01)


def test_a_step_is_never_fed_forward() -> None:
    ref = ReferenceParams(type='step', offset_n=0.0, amplitude_n=0.5, start_time_s=1.0)
    t = np.array([0.999, 0.9995, 1.0])
    assert np.all(feedforward_rate(ref, t, 1e-3, 'secant') == 0.0)


@pytest.mark.parametrize(
    ('changes', 'named'),
    [({'type': 'square'}, 'type'), ({'frequency_hz': -1.0}, 'frequency_hz'),
     ({'offset_n': math.nan}, 'offset_n'), ({'duration_s': 0.0}, 'duration_s')],
)
def test_invalid_references_are_rejected_with_the_name(changes: dict[str, object], named: str) -> None:
    with pytest.raises(ReferenceError, match=named):
        ReferenceParams(**changes)  # type: ignore[arg-type]


def test_unknown_feedforward_mode_is_rejected() -> None:
    with pytest.raises(ReferenceError, match='feedforward mode'):
        feedforward_rate(ReferenceParams(), 0.0, 1e-3, 'euler')
