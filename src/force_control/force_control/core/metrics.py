"""Error metrics of a force-control run, from sampled time series (no ROS, no bags).

Relative force error (DESIGN section 7): peak |df| over the steady-state window divided by the
reference amplitude, x 100; the RMS of df over the same window likewise. For a sine the window
is the whole number of periods that ends at the last sample and starts no earlier than
``transient_s`` after the reference starts nor before the second half of the run. For other
references it is the second half of the run after ``transient_s``.

Step responses: the time constant is the time from the step to 63.2 % of the change, settling
time the last time the force is outside a 2 % band around the target, overshoot the largest
excursion past the target (% of the step), steady error the mean offset over the last 20 % of
the run (% of the step).

The inner loop (``inner_loop_metrics``) and the compliance estimate (``estimate_metrics``)
are measured over the same steady window: the velocity error against the law's velocity,
and gamma_hat's steady mean, ripple and settling time (see each).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from force_control.core.reference import ReferenceParams
from force_control.errors import ForceControlError

FloatArray = npt.NDArray[np.float64]
BoolArray = npt.NDArray[np.bool_]


class AnalysisError(ForceControlError, ValueError):
    """The data cannot give the requested metric (too short, no reference amplitude, ...)."""


def reference_scale_n(ref: ReferenceParams) -> float:
    """The force the relative errors are divided by: |amplitude|, or |offset| if constant."""
    scale = abs(ref.offset_n) if ref.type == 'constant' else abs(ref.amplitude_n)
    if scale == 0:
        msg = f'reference {ref.type} has zero amplitude and offset; relative errors are undefined'
        raise AnalysisError(msg)
    return scale


def steady_window(time_s: FloatArray, ref: ReferenceParams, transient_s: float = 0.0) -> BoolArray:
    """Mask of the samples in the steady-state window (see the module docstring)."""
    if time_s.size < 2:
        msg = f'{time_s.size} samples are too few to analyse'
        raise AnalysisError(msg)
    dt = float(time_s[1] - time_s[0])
    end = float(time_s[-1]) + dt
    begin = max(ref.start_time_s + transient_s, ref.start_time_s + 0.5 * (end - ref.start_time_s))
    period = ref.period_s
    if math.isfinite(period):
        periods = math.floor((end - begin) / period + 1e-9)
        if periods < 1:
            msg = f'the run ends at {end:g} s: no whole {period:g} s period fits after {begin:g} s; run longer'
            raise AnalysisError(msg)
        begin = end - periods * period
    mask: BoolArray = time_s >= begin - 1e-9 * dt
    return mask


@dataclass(frozen=True)
class TrackingErrors:
    """Peak and RMS of df over the steady window, in % of the reference scale."""

    peak_error_pct: float
    rms_error_pct: float
    window_start_s: float


def tracking_errors(
    time_s: FloatArray,
    force_n: FloatArray,
    desired_n: FloatArray,
    ref: ReferenceParams,
    transient_s: float = 0.0,
) -> TrackingErrors:
    """Relative peak and RMS force error; samples with a NaN force (dropouts) are skipped."""
    mask = steady_window(time_s, ref, transient_s) & np.isfinite(force_n)
    if not mask.any():
        msg = 'no finite force samples in the steady-state window'
        raise AnalysisError(msg)
    error = force_n[mask] - desired_n[mask]
    scale = reference_scale_n(ref)
    return TrackingErrors(
        peak_error_pct=float(np.max(np.abs(error)) / scale * 100.0),
        rms_error_pct=float(np.sqrt(np.mean(error * error)) / scale * 100.0),
        window_start_s=float(time_s[mask][0]),
    )


@dataclass(frozen=True)
class StepMetrics:
    """First-order step response figures (s, %)."""

    time_constant_s: float
    settling_time_s: float
    overshoot_pct: float
    steady_error_pct: float


def step_metrics(time_s: FloatArray, force_n: FloatArray, ref: ReferenceParams) -> StepMetrics:
    """Time constant, 2 % settling time, overshoot and steady error of a step response."""
    if ref.type != 'step':
        msg = f'step metrics need a step reference, not {ref.type}'
        raise AnalysisError(msg)
    after = time_s >= ref.start_time_s
    if after.sum() < 10:
        msg = 'fewer than 10 samples after the step'
        raise AnalysisError(msg)
    t = time_s[after] - ref.start_time_s
    f = force_n[after]
    size = ref.amplitude_n
    scale = reference_scale_n(ref)
    target = ref.offset_n + size
    progress = (f - f[0]) / (target - f[0]) if target != f[0] else np.ones_like(f)
    reached = np.nonzero(progress >= 1.0 - math.exp(-1.0))[0]
    time_constant = float(t[reached[0]]) if reached.size else math.inf
    outside = np.nonzero(np.abs(f - target) > 0.02 * scale)[0]
    if outside.size == 0:
        settling = 0.0
    elif outside[-1] == f.size - 1:
        settling = math.inf
    else:
        settling = float(t[outside[-1] + 1])
    overshoot = float(max(0.0, np.max((f - target) * np.sign(size))) / scale * 100.0)
    tail = f[int(0.8 * f.size) :]
    steady = float(abs(np.mean(tail) - target) / scale * 100.0)
    return StepMetrics(time_constant, settling, overshoot, steady)


@dataclass(frozen=True)
class InnerLoopMetrics:
    """How well the inner loop followed the law's velocity over the steady window.

    The velocity error of sample n is the axis velocity at t_n+1 (along the force axis, +
    pressing) minus the velocity xd_dot_n the law asked for over [t_n, t_n+1]: what the servo
    made of the reference it held. DESIGN section 3: with |velocity error| <= M, TTC's steady
    force error is at most M / k_f, so ``force_error_bound_ratio`` (peak |df| over M / k_f)
    is at most about 1 where that theory applies (TTC, TTCA with a converged estimate).
    """

    velocity_reference_peak_m_per_s: float
    velocity_error_peak_pct: float  # of the reference's peak
    velocity_error_rms_pct: float
    force_error_bound_ratio: float


def velocity_error(xd_dot_m_per_s: FloatArray, velocity_m_per_s: FloatArray) -> FloatArray:
    """Sample n's inner-loop velocity error: the velocity at t_n+1 minus xd_dot_n, the
    velocity asked for over [t_n, t_n+1] (NaN for the last sample, which has no next one)."""
    error = np.full(xd_dot_m_per_s.shape, np.nan)
    error[:-1] = velocity_m_per_s[1:] - xd_dot_m_per_s[:-1]
    return error


def inner_loop_metrics(
    time_s: FloatArray,
    xd_dot_m_per_s: FloatArray,
    velocity_m_per_s: FloatArray,
    df_n: FloatArray,
    k_f: float,
    ref: ReferenceParams,
    transient_s: float = 0.0,
) -> InnerLoopMetrics:
    """The inner loop's figures; samples whose velocity is unknown (NaN) are skipped."""
    error = velocity_error(xd_dot_m_per_s, velocity_m_per_s)
    mask = steady_window(time_s, ref, transient_s) & np.isfinite(error) & np.isfinite(df_n)
    if not mask.any():
        msg = 'no sample of the steady window has a measured velocity'
        raise AnalysisError(msg)
    peak_reference = float(np.max(np.abs(xd_dot_m_per_s[mask])))
    if peak_reference == 0:
        msg = 'the law asked for no velocity over the steady window'
        raise AnalysisError(msg)
    e = error[mask]
    peak_error = float(np.max(np.abs(e)))
    peak_df = float(np.max(np.abs(df_n[mask])))
    return InnerLoopMetrics(
        velocity_reference_peak_m_per_s=peak_reference,
        velocity_error_peak_pct=peak_error / peak_reference * 100.0,
        velocity_error_rms_pct=float(np.sqrt(np.mean(e * e))) / peak_reference * 100.0,
        force_error_bound_ratio=peak_df / (peak_error / k_f) if peak_error > 0 else math.inf,
    )


# The band of the convergence time, in the metric's name: gamma_hat_settle_5pct_s.
SETTLE_BAND = 0.05


@dataclass(frozen=True)
class EstimateMetrics:
    """The compliance estimate over the steady window, and when it settled."""

    steady_mean_m_per_n: float
    ripple_pct: float  # +- half its peak-to-peak over the window, % of the mean
    settle_s: float  # from then on within SETTLE_BAND of the steady mean (inf: it leaves the band)


def estimate_metrics(
    time_s: FloatArray, gamma_hat: FloatArray, ref: ReferenceParams, transient_s: float = 0.0
) -> EstimateMetrics:
    """gamma_hat's steady mean and ripple, and the first time after which it stays within
    SETTLE_BAND of that mean to the end of the run (the time of its first sample if it never
    left the band; inf if it is outside the band at the last sample)."""
    window = steady_window(time_s, ref, transient_s)
    steady = gamma_hat[window]
    mean = float(np.mean(steady))
    if mean == 0 or not math.isfinite(mean):
        msg = f'gamma_hat has a steady mean of {mean!r}: no relative band'
        raise AnalysisError(msg)
    ripple = float((np.max(steady) - np.min(steady)) / 2.0 / abs(mean) * 100.0)
    outside = np.nonzero(np.abs(gamma_hat - mean) > SETTLE_BAND * abs(mean))[0]
    if outside.size == 0:
        settle = float(time_s[0])
    elif outside[-1] + 1 >= time_s.size:
        settle = math.inf
    else:
        settle = float(time_s[outside[-1] + 1])
    return EstimateMetrics(mean, ripple, settle)


def seen_compliance(time_s: FloatArray, xd_dot_m_per_s: FloatArray, force_n: FloatArray, ref: ReferenceParams) -> float:
    """The compliance the law's motion meets (m/N): over the steady window, the least-squares
    slope of the law's own velocity integrated over time (+: pressing harder) against the force
    it measured. It is what TTC's gamma should be, and what TTCA's estimate converges to: the
    surface's compliance in series with whatever else yields between the command and the contact
    (an arm's joint servos), as the inner loop passes the motion on. Needs a force that varies
    over the window (a sine or a chirp); a sample without a law's velocity (a safe stop) adds no
    motion."""
    if ref.type not in ('sine', 'chirp'):
        msg = f'a {ref.type} reference does not vary the force: no compliance to fit (a sine or chirp does)'
        raise AnalysisError(msg)
    window = steady_window(time_s, ref)
    # The velocity of sample n moves the axis over [t_n, t_n+1]: the travel at t_n is that of the samples before it.
    moved = np.nan_to_num(xd_dot_m_per_s[:-1], nan=0.0) * np.diff(time_s)
    travel = np.concatenate(([0.0], np.cumsum(moved)))[window]
    force = force_n[window]
    valid = np.isfinite(force)
    if np.count_nonzero(valid) < 2 or np.ptp(force[valid]) == 0:
        msg = 'the force does not vary over the steady window: no compliance to fit'
        raise AnalysisError(msg)
    slope = np.polyfit(force[valid], travel[valid], 1)[0]
    return float(slope)
