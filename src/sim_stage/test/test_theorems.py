"""The theory of DESIGN.md section 3, as property tests over random gains and references.

Every run goes through the real law, plant and sensor kernels via the offline simulator (or
the single-step classes where a test injects a disturbance). The sensor is ideal here
(no noise, no converter) because the theorems are about the laws, not the sensor.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
from axis_models import ideal_plant, node_sensor, scenario_of
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from force_control.config import DEFAULTS
from force_control.core.laws import ForceLaw
from force_control.core.reference import ReferenceParams, evaluate, feedforward_rate
from force_control.core.servo import pi_force_gain_limit
from sim_stage.models.plant import Plant
from sim_stage.models.plant_params import PlantParams
from sim_stage.offline import simulate

IDEAL_SENSOR = node_sensor(noise_std_n=0.0, bits=0)
K = 86.9
EXACT_LOOP = ideal_plant(inner_loop='exact', stiffness_n_per_m=K)
FAST = settings(max_examples=25, deadline=None)


def sine(offset: float, amplitude: float, frequency: float) -> ReferenceParams:
    return replace(DEFAULTS.reference, type='sine', offset_n=offset, amplitude_n=amplitude, frequency_hz=frequency)


def preloaded(plant: PlantParams, force_n: float) -> PlantParams:
    """The plant at rest, pressing with ``force_n``."""
    return replace(plant, initial_position_m=plant.surface_position_m + force_n / plant.stiffness_n_per_m)


@FAST
@given(
    k_f=st.floats(0.2, 2.0),
    frequency=st.floats(0.25, 3.0),
    amplitude=st.floats(0.05, 0.25),
    alpha=st.floats(1.0, 20.0),
    estimate_error=st.floats(-0.3, 0.3),
)
def test_exact_tracking_ttc_and_ttca_drive_df_below_1e_6_within_20_s_and_spr_does_not(
    k_f: float, frequency: float, amplitude: float, alpha: float, estimate_error: float
) -> None:
    gamma = 1.0 / K
    w = 2 * math.pi * frequency
    # TTCA needs enough excitation to converge in 20 s: the estimate error decays at about
    # alpha (A w)^2 / (2 k_f) per second; ask for e^-16 of it by t = 15 s.
    assume(alpha * (amplitude * w) ** 2 / (2 * k_f) * 15.0 > 16.0)
    ref = sine(0.3, amplitude, frequency)
    base = replace(
        DEFAULTS.law,
        k_f=k_f,
        alpha=alpha,
        gamma=gamma,
        excitation_threshold_n_per_s=0.0,
        gamma_hat_initial=gamma * (1 + estimate_error),
    )
    plant = preloaded(EXACT_LOOP, 0.3)
    runs = [
        scenario_of(law=replace(base, controller=c), reference=ref, plant=plant, sensor=IDEAL_SENSOR, duration_s=20.0)
        for c in ('spr', 'ttc', 'ttca')
    ]
    tr = simulate(runs)
    last_second = tr.time_s >= 19.0
    peak = np.abs(tr.force_error_n[:, last_second]).max(axis=1)
    assert peak[1] < 1e-6, f'TTC |df| = {peak[1]:.3g} N'
    assert peak[2] < 1e-6, f'TTCA |df| = {peak[2]:.3g} N'
    # SPR lags a moving reference: |df| ~ A w / sqrt(w^2 + (k k_f)^2), far above 1e-6.
    assert peak[0] > 0.5 * amplitude * w / math.hypot(w, K * k_f)


@settings(max_examples=15, deadline=None)
@given(
    k_f=st.floats(0.1, 2.0),
    bound=st.floats(1e-4, 1e-2),
    frequency=st.floats(0.25, 3.0),
    seed=st.integers(0, 2**32 - 1),
)
def test_bounded_velocity_error_m_keeps_ttc_error_within_m_over_k_f(
    k_f: float, bound: float, frequency: float, seed: int
) -> None:
    dt = 1e-3
    ref = sine(0.5, 0.2, frequency)
    law = ForceLaw(replace(DEFAULTS.law, controller='ttc', k_f=k_f, gamma=1.0 / K, blend_time_s=0.0))
    plant = Plant(preloaded(EXACT_LOOP, 0.5), dt)
    rng = np.random.default_rng(seed)
    disturbance = rng.uniform(-bound, bound, 10000)  # the inner loop's velocity error
    t = np.arange(10000) * dt
    desired = evaluate(ref, t)[0]
    rate = feedforward_rate(ref, t, dt)
    worst = 0.0
    for n in range(10000):
        error = plant.contact_force_n() - desired[n]
        worst = max(worst, abs(error))
        plant.step(law.step(plant.contact_force_n(), float(desired[n]), float(rate[n]), dt) + disturbance[n])
    assert worst <= bound / k_f * (1 + 1e-9)


@FAST
@given(
    k_f=st.floats(0.1, 2.0),
    alpha=st.floats(0.5, 20.0),
    frequency=st.floats(0.25, 3.0),
    estimate_error=st.floats(-0.5, 0.5).filter(lambda e: abs(e) > 0.01),
)
def test_ttca_lyapunov_function_never_increases_and_gamma_hat_stays_bounded(
    k_f: float, alpha: float, frequency: float, estimate_error: float
) -> None:
    """V = df^2/2 + k gamma_tilde^2/(2 alpha) is non-increasing (dV/dt = -k k_f df^2).

    Sampled at 1 kHz this holds exactly, sample by sample, under the condition the law's
    docstring derives, 2 k alpha (fd_dot dt)^2 <= 1 - (1 - k k_f dt)^2.
    """
    dt = 1e-3
    gamma = 1.0 / K
    amplitude = 0.2
    peak_rate = amplitude * 2 * math.pi * frequency
    assume(2 * K * alpha * (peak_rate * dt) ** 2 <= 1 - (1 - K * k_f * dt) ** 2)
    law = replace(
        DEFAULTS.law,
        controller='ttca',
        k_f=k_f,
        alpha=alpha,
        gamma=gamma,
        blend_time_s=0.0,
        excitation_threshold_n_per_s=0.0,
        gamma_hat_initial=gamma * (1 + estimate_error),
    )
    tr = simulate(
        [
            scenario_of(
                law=law,
                reference=sine(0.3, amplitude, frequency),
                plant=preloaded(EXACT_LOOP, 0.3),
                sensor=IDEAL_SENSOR,
                duration_s=10.0,
                dt_s=dt,
            )
        ]
    )
    df = tr.force_error_n[0]
    gamma_tilde = tr.gamma_hat[0] - gamma  # the estimate in force over [t_n, t_n+1]
    v = df**2 / 2 + K * gamma_tilde**2 / (2 * alpha)
    v0 = v[0]
    assert np.max(np.diff(v)) <= 1e-12 * v0  # round-off only
    assert v[-1] < v0
    assert np.max(np.abs(gamma_tilde)) <= math.sqrt(2 * alpha * v0 / K) * (1 + 1e-9)


def whole_ns(dt_s: float) -> float:
    """A step the stage can stamp: a whole number of nanoseconds."""
    return round(dt_s * 1e9) / 1e9


def slowest_decay_rate(poly: list[float]) -> float:
    return float(-np.max(np.roots(poly).real))


@FAST
@given(k_f=st.floats(1e-3, 1e3), backdrivable=st.booleans())
def test_every_k_f_is_stable_under_a_p_velocity_loop(k_f: float, backdrivable: bool) -> None:
    """Continuous-time result: the sample time is kept small against the loop's poles.

    (Sampled at 1 kHz with the JHU stage the loop stays stable up to k_f of about 25; the
    theorem concerns the continuous loop, so dt shrinks with k_f here.)
    """
    m, kv = 412.0, 30000.0
    kb = K if backdrivable else 0.0
    rate = slowest_decay_rate([m, kv + 0.0, kv * K * k_f + kb])
    assert rate > 0
    dt = whole_ns(min(1e-3, 0.2 / (K * k_f), 0.2 * m / kv))
    duration = min(60.0, 12.0 / rate)
    plant = preloaded(ideal_plant(mass_kg=m, k_v_ns_per_m=kv, backdrivable=backdrivable), 0.3)
    law = replace(DEFAULTS.law, controller='spr', k_f=k_f, velocity_limit_m_per_s=1e3)
    ref = replace(DEFAULTS.reference, type='constant', offset_n=0.35)
    tr = simulate([scenario_of(law=law, reference=ref, plant=plant, sensor=IDEAL_SENSOR, duration_s=duration, dt_s=dt)])
    # A backdrivable P servo holds the contact force with a velocity error, so the loop settles
    # at df* = -f_d / (1 + k_v k_f) rather than 0: stability means converging to it.
    settled = -0.35 / (1 + kv * k_f) if backdrivable else 0.0
    deviation = np.abs(tr.force_error_n[0] - settled)
    assert np.all(np.isfinite(deviation))
    assert deviation[-max(1, deviation.size // 10) :].max() < 0.1 * deviation[0]


@FAST
@given(
    mass=st.floats(50.0, 1000.0),
    kv=st.floats(5e3, 5e4),
    ki_excess=st.floats(1.5, 10.0),
    backdrivable=st.booleans(),
)
def test_pi_velocity_loop_is_stable_just_below_the_computed_k_f_limit_and_unstable_just_above(
    mass: float, kv: float, ki_excess: float, backdrivable: bool
) -> None:
    ki = ki_excess * kv**2 / mass  # a bounded k_f range exists only when m k_i > k_v^2
    limit = pi_force_gain_limit(mass, kv, ki, K, backdrivable)
    assert math.isfinite(limit) and limit > 0
    kb = K if backdrivable else 0.0
    plant = preloaded(
        ideal_plant(mass_kg=mass, k_v_ns_per_m=kv, inner_loop='pi', k_i_n_per_m=ki, backdrivable=backdrivable), 0.3
    )
    ref = replace(DEFAULTS.reference, type='constant', offset_n=0.35)
    scenarios, spans = [], []
    for factor in (0.9, 1.1):
        k_f = factor * limit
        poly = [mass, kv, kv * K * k_f + ki + kb, ki * K * k_f]
        roots = np.roots(poly)
        oscillation = float(np.max(np.abs(roots.imag)))
        growth = float(np.max(roots.real))
        spans.append(min(20.0, 6.0 / abs(growth)))
        dt = whole_ns(min(1e-4, 0.02 / oscillation))
        scenarios.append((k_f, dt))
    duration = min(spans)
    peaks = []
    for k_f, dt in scenarios:
        law = replace(DEFAULTS.law, controller='spr', k_f=k_f, velocity_limit_m_per_s=1e3)
        tr = simulate(
            [scenario_of(law=law, reference=ref, plant=plant, sensor=IDEAL_SENSOR, duration_s=duration, dt_s=dt)]
        )
        df = np.abs(tr.force_error_n[0])
        quarter = df.size // 4
        peaks.append((df[quarter : 2 * quarter].max(), df[-quarter:].max()))
    (below_early, below_late), (above_early, above_late) = peaks
    assert below_late < below_early, 'just below the limit the oscillation must decay'
    assert above_late > above_early, 'just above the limit the oscillation must grow'


def test_pi_limit_is_infinite_when_the_integral_gain_is_mild() -> None:
    assert pi_force_gain_limit(412.0, 30000.0, 1e5, K) == math.inf
