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
