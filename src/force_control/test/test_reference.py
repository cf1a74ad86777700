"""References: values and analytic derivatives agree with finite differences; the secant rate;
the multisine's bound and seeding; the node's scalar path and the offline arrays agree bit for bit."""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from force_control.config import DEFAULTS, controller_config, load_controller
from force_control.core.reference import (
    MAX_COMPONENTS,
    Reference,
    ReferenceError,
    ReferenceParams,
    evaluate,
    feedforward_rate,
    sampled,
)
from force_control.core.timebase import sample_times_s
from force_control.errors import ParamsError

CONFIG = Path(__file__).resolve().parents[1] / 'config'  # the package's own, as installed

SMOOTH_TYPES = ('constant', 'ramp', 'sine', 'chirp', 'min_jerk')


def assert_derivatives_match_differences(
    ref: ReferenceParams, t: np.ndarray, h: float, offset: float, amplitude: float, top_frequency_hz: float
) -> None:
    """fd_dot and fd_ddot of ``ref`` at ``t`` against central differences with step ``h`` (s)."""
    _, df, ddf = evaluate(ref, t)
    f_plus, df_plus, _ = evaluate(ref, t + h)
    f_minus, df_minus, _ = evaluate(ref, t - h)
    scale = abs(amplitude) * (1 + 2 * math.pi * top_frequency_hz) ** 2
    # Central differences lose about eps |f| / h to round-off (the offset counts too).
    floor = 1e-15 * (abs(offset) + abs(amplitude)) / h + 1e-12
    np.testing.assert_allclose(df, (f_plus - f_minus) / (2 * h), atol=1e-6 * scale + floor)
    np.testing.assert_allclose(ddf, (df_plus - df_minus) / (2 * h), atol=1e-5 * scale + floor * max(scale, 1.0))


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
    kind: str,
    offset: float,
    amplitude: float,
    frequency: float,
    frequency_end: float,
    start: float,
    duration: float,
) -> None:
    ref = replace(
        DEFAULTS.reference,
        type=kind,
        offset_n=offset,
        amplitude_n=amplitude,
        frequency_hz=frequency,
        frequency_end_hz=frequency_end,
        start_time_s=start,
        duration_s=duration,
    )
    h = 1e-6
    t = np.linspace(0, start + duration + 2, 2001)
    # Keep away from the kinks (start, start + duration), where one-sided derivatives differ.
    t = t[(np.abs(t - start) > 1e-3) & (np.abs(t - start - duration) > 1e-3)]
    assert_derivatives_match_differences(ref, t, h, offset, amplitude, max(frequency, frequency_end))


def test_sine_is_offset_plus_amplitude_sine_from_the_start_time() -> None:
    ref = replace(DEFAULTS.reference, type='sine', offset_n=0.3, amplitude_n=0.2, frequency_hz=2.0, start_time_s=1.0)
    f, df, _ = evaluate(ref, np.array([0.5, 1.0, 1.125, 1.25]))
    np.testing.assert_allclose(f, [0.3, 0.3, 0.5, 0.3], atol=1e-15)
    assert df[0] == 0.0
    assert df[1] == pytest.approx(0.2 * 4 * math.pi)


def test_step_ramp_and_min_jerk_reach_offset_plus_amplitude() -> None:
    for kind in ('step', 'ramp', 'min_jerk'):
        ref = replace(DEFAULTS.reference, type=kind, offset_n=0.1, amplitude_n=0.5, start_time_s=1.0, duration_s=2.0)
        f, df, _ = evaluate(ref, np.array([0.0, 3.5]))
        np.testing.assert_allclose(f, [0.1, 0.6])
        np.testing.assert_allclose(df, [0.0, 0.0])


def test_min_jerk_starts_and_ends_at_rest_with_zero_acceleration() -> None:
    ref = replace(DEFAULTS.reference, type='min_jerk', offset_n=0.0, amplitude_n=1.0, duration_s=2.0)
    _, df, ddf = evaluate(ref, np.array([0.0, 2.0]))
    np.testing.assert_allclose(df, 0.0, atol=1e-15)
    np.testing.assert_allclose(ddf, 0.0, atol=1e-12)
    f, _, _ = evaluate(ref, np.array([1.0]))
    assert f[0] == pytest.approx(0.5)


def test_chirp_frequency_sweeps_linearly_then_holds() -> None:
    ref = replace(
        DEFAULTS.reference,
        type='chirp',
        offset_n=0.0,
        amplitude_n=1.0,
        frequency_hz=1.0,
        frequency_end_hz=3.0,
        duration_s=4.0,
    )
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
    ref = replace(DEFAULTS.reference, type='sine', offset_n=0.3, amplitude_n=0.2, frequency_hz=frequency)
    dt = 1e-3
    t = t0 + np.arange(100) * dt
    rate = feedforward_rate(ref, t, dt, 'secant')
    f = evaluate(ref, t)[0]
    f_next = evaluate(ref, t + dt)[0]
    np.testing.assert_allclose(f + rate * dt, f_next, atol=1e-14)
    analytic = feedforward_rate(ref, t, dt, 'analytic')
    np.testing.assert_allclose(rate, analytic, atol=0.5 * dt * 0.2 * (2 * math.pi * frequency) ** 2 * 1.01)


def test_a_step_is_never_fed_forward() -> None:
    ref = replace(DEFAULTS.reference, type='step', offset_n=0.0, amplitude_n=0.5, start_time_s=1.0)
    t = np.array([0.999, 0.9995, 1.0])
    assert np.all(feedforward_rate(ref, t, 1e-3, 'secant') == 0.0)


def multisine(**changes: object) -> ReferenceParams:
    values: dict[str, object] = {
        'type': 'multisine',
        'offset_n': 0.3,
        'amplitude_n': 0.2,
        'frequency_hz': 0.1,
        'frequency_end_hz': 2.0,
        'components': 5,
        'seed': 0,
        **changes,
    }
    return replace(DEFAULTS.reference, **values)  # type: ignore[arg-type]


@settings(max_examples=40, deadline=None)
@given(
    offset=st.floats(-1, 1),
    amplitude=st.floats(-1, 1),
    low=st.floats(0.05, 5),
    high=st.floats(0.05, 5),
    components=st.integers(1, MAX_COMPONENTS),
    seed=st.integers(0, 2**63 - 1),
    start=st.floats(0, 2),
)
def test_multisine_derivatives_match_finite_differences(
    offset: float,
    amplitude: float,
    low: float,
    high: float,
    components: int,
    seed: int,
    start: float,
) -> None:
    ref = multisine(
        offset_n=offset,
        amplitude_n=amplitude,
        frequency_hz=low,
        frequency_end_hz=high,
        components=components,
        seed=seed,
        start_time_s=start,
    )
    h = 1e-6
    t = np.linspace(0, start + 10, 2001)
    t = t[np.abs(t - start) > 1e-3]  # f_d jumps at the start (random phases)
    assert_derivatives_match_differences(ref, t, h, offset, amplitude, max(low, high))


@settings(max_examples=40, deadline=None)
@given(
    offset=st.floats(-1, 1),
    amplitude=st.floats(-1, 1),
    components=st.integers(1, MAX_COMPONENTS),
    seed=st.integers(0, 2**63 - 1),
)
def test_multisine_stays_within_amplitude_of_the_offset(
    offset: float,
    amplitude: float,
    components: int,
    seed: int,
) -> None:
    ref = multisine(offset_n=offset, amplitude_n=amplitude, components=components, seed=seed)
    f, _, _ = evaluate(ref, np.arange(0.0, 200.0, 1e-3))
    # Rounding only: each sine is within [-1, 1], the sum within components, scaled by amplitude / components.
    assert np.max(np.abs(f - offset)) <= abs(amplitude) * (1 + 1e-12) + 1e-15


def test_multisine_is_log_spaced_sines_of_amplitude_over_components_with_seeded_phases() -> None:
    ref = multisine(components=4, seed=3)
    frequencies, phases = ref.multisine_components()
    np.testing.assert_allclose(frequencies, [0.1, 0.1 * 20 ** (1 / 3), 0.1 * 20 ** (2 / 3), 2.0], rtol=1e-12)
    assert np.all((phases >= 0) & (phases < 2 * math.pi))
    t = np.linspace(0.0, 30.0, 3001)
    expected = 0.3 + sum(0.05 * np.sin(2 * math.pi * fi * t + pi) for fi, pi in zip(frequencies, phases, strict=True))
    np.testing.assert_allclose(evaluate(ref, t)[0], expected, atol=1e-12)
    before, rate, _ = evaluate(multisine(start_time_s=1.0), np.array([0.0, 0.999]))
    np.testing.assert_array_equal(before, [0.3, 0.3])
    np.testing.assert_array_equal(rate, [0.0, 0.0])


def test_multisine_same_seed_same_trajectory_other_seed_another() -> None:
    t = np.arange(0.0, 20.0, 1e-3)
    first = evaluate(multisine(seed=7), t)
    again = evaluate(multisine(seed=7), t)
    other = evaluate(multisine(seed=8), t)
    for a, b in zip(first, again, strict=True):
        np.testing.assert_array_equal(a, b)
    assert np.max(np.abs(first[0] - other[0])) > 0.01


@pytest.mark.parametrize('mode', ['secant', 'analytic'])
@pytest.mark.parametrize(
    'ref',
    [
        multisine(seed=11),
        multisine(components=16, frequency_end_hz=5.0, start_time_s=0.25),
        replace(DEFAULTS.reference, type='sine', frequency_hz=1.5),
        replace(DEFAULTS.reference, type='chirp', duration_s=3.0),
    ],
    ids=['multisine', 'multisine16_delayed', 'sine', 'chirp'],
)
def test_the_node_path_and_the_offline_path_are_bit_identical(ref: ReferenceParams, mode: str) -> None:
    dt_ns = 1_000_000
    times = np.concatenate([sample_times_s(5000, dt_ns), sample_times_s(3_600_000, dt_ns)[-2000:]])
    desired, rate = sampled(ref, times, dt_ns / 1e9, mode)
    node = Reference(ref, dt_ns / 1e9, mode)
    scalar = np.array([node.sample(t) for t in times])
    np.testing.assert_array_equal(scalar[:, 0], desired)
    np.testing.assert_array_equal(scalar[:, 1], rate)


@settings(max_examples=20, deadline=None)
@given(seed=st.integers(0, 1000), t0=st.floats(0, 3600))
def test_multisine_secant_rate_integrates_to_the_exact_increment(seed: int, t0: float) -> None:
    ref = multisine(seed=seed)
    dt = 1e-3
    t = t0 + np.arange(100) * dt
    rate = feedforward_rate(ref, t, dt, 'secant')
    np.testing.assert_allclose(evaluate(ref, t)[0] + rate * dt, evaluate(ref, t + dt)[0], atol=1e-14)
    # The secant is the analytic rate to within half a period of its largest second derivative.
    bound = 0.5 * dt * 0.2 * (2 * math.pi * 2.0) ** 2 * 1.01
    np.testing.assert_allclose(rate, feedforward_rate(ref, t, dt, 'analytic'), atol=bound)


def test_a_multisine_jump_at_its_start_is_not_fed_forward() -> None:
    ref = multisine(start_time_s=1.0, seed=5)
    jump = evaluate(ref, np.array([1.0]))[0][0] - 0.3
    assert abs(jump) > 1e-3
    rate = feedforward_rate(ref, np.array([0.998, 0.9995, 0.9999999]), 1e-3, 'secant')
    np.testing.assert_array_equal(rate, 0.0)


@pytest.mark.parametrize(
    ('values', 'named'),
    [
        ({'reference.type': 'square'}, 'type'),
        ({'reference.frequency_hz': -1.0}, 'frequency_hz'),
        ({'reference.offset_n': math.nan}, 'offset_n'),
        ({'reference.duration_s': 0.0}, 'duration_s'),
        ({'reference.components': 0}, 'components'),
        ({'reference.components': MAX_COMPONENTS + 1}, 'components'),
        ({'reference.components': 2.5}, 'components'),
        ({'reference.seed': -1}, 'seed'),
        ({'reference.type': 'multisine', 'reference.frequency_hz': 0.0}, 'frequency_hz'),
        ({'reference.type': 'multisine', 'reference.frequency_end_hz': 0.0}, 'frequency_end_hz'),
    ],
)
def test_invalid_references_are_refused_naming_the_parameter(values: dict[str, object], named: str) -> None:
    with pytest.raises(ParamsError, match=rf'reference\.{named}'):
        controller_config(values)


def test_multisine_parameters_reach_the_reference_from_a_params_file_and_bad_ones_are_refused(tmp_path: Path) -> None:
    path = tmp_path / 'multisine.yaml'
    path.write_text(
        'outer_force_controller:\n  ros__parameters:\n    reference:\n      type: multisine\n'
        '      frequency_hz: 0.1\n      frequency_end_hz: 2.0\n      components: 7\n      seed: 42\n'
    )
    config = load_controller([CONFIG / 'outer_force_controller.yaml', path])
    assert config.reference == multisine(components=7, seed=42)
    with pytest.raises(ParamsError, match=r'reference\.components'):
        load_controller([path], overrides={'reference.components': 17})
    with pytest.raises(ParamsError, match=r'reference\.frequency_hz'):
        load_controller([path], overrides={'reference.frequency_hz': 0.0})


def test_unknown_feedforward_mode_is_rejected() -> None:
    with pytest.raises(ReferenceError, match='feedforward mode'):
        feedforward_rate(DEFAULTS.reference, 0.0, 1e-3, 'euler')
