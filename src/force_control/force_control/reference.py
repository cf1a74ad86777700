"""Desired-force trajectories f_d(t) with their first and second derivatives, analytically.

Every type holds ``offset_n`` before ``start_time_s``; time is simulated (or ROS) time in s.

==========  ==============================================================================
constant    f_d = offset
step        offset, then offset + amplitude from start_time (derivatives 0 on both sides)
ramp        offset -> offset + amplitude linearly over duration
sine        offset + amplitude sin(2 pi frequency (t - start_time))
chirp       sine whose frequency sweeps linearly frequency -> frequency_end over duration,
            then stays at frequency_end
min_jerk    offset -> offset + amplitude along the minimum-jerk quintic over duration
==========  ==============================================================================

``feedforward_rate`` gives the rate the law's feed-forward should use in a sampled loop: the
analytic fd_dot, or the mean slope over the coming hold interval (the "secant"), which is
what a velocity command held for one period must supply for the force to follow f_d exactly.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from force_control.errors import ForceControlError
from sim_stage.paramspec import require_number

FloatArray = npt.NDArray[np.float64]

REFERENCE_TYPES = ('constant', 'step', 'ramp', 'sine', 'chirp', 'min_jerk')
FEEDFORWARD_MODES = ('secant', 'analytic')


class ReferenceError(ForceControlError, ValueError):
    """A reference parameter is invalid."""


@dataclass(frozen=True)
class ReferenceParams:
    """A desired-force trajectory (N, s, Hz)."""

    type: str = 'sine'
    offset_n: float = 0.3
    amplitude_n: float = 0.2
    frequency_hz: float = 0.5
    frequency_end_hz: float = 3.0
    start_time_s: float = 0.0
    duration_s: float = 1.0

    def __post_init__(self) -> None:
        if self.type not in REFERENCE_TYPES:
            msg = f'reference.type {self.type!r} is not one of {", ".join(REFERENCE_TYPES)}'
            raise ReferenceError(msg)
        for name in ('offset_n', 'amplitude_n', 'start_time_s'):
            require_number(f'reference.{name}', getattr(self, name), ReferenceError)
        for name in ('frequency_hz', 'frequency_end_hz'):
            require_number(f'reference.{name}', getattr(self, name), ReferenceError, minimum=0.0)
        require_number('reference.duration_s', self.duration_s, ReferenceError, minimum=0.0,
                       exclusive_minimum=True)

    @property
    def period_s(self) -> float:
        """Period of the periodic part (s), inf for aperiodic references."""
        if self.type == 'sine' and self.frequency_hz > 0:
            return 1.0 / self.frequency_hz
        return math.inf


def evaluate(ref: ReferenceParams, time_s: npt.ArrayLike) -> tuple[FloatArray, FloatArray, FloatArray]:
    """(f_d (N), fd_dot (N/s), fd_ddot (N/s^2)) at ``time_s`` (any shape, vectorised)."""
    t = np.asarray(time_s, dtype=np.float64)
    tau = t - ref.start_time_s
    active = tau >= 0.0
    zero = np.zeros_like(t)
    a = ref.amplitude_n
    if ref.type == 'constant':
        return np.full_like(t, ref.offset_n), zero, zero.copy()
    if ref.type == 'step':
        return ref.offset_n + np.where(active, a, 0.0), zero, zero.copy()
    if ref.type == 'ramp':
        inside = active & (tau <= ref.duration_s)
        s = np.clip(tau / ref.duration_s, 0.0, 1.0)
        return ref.offset_n + a * s, np.where(inside, a / ref.duration_s, 0.0), zero
    if ref.type == 'min_jerk':
        d = ref.duration_s
        s = np.clip(tau / d, 0.0, 1.0)
        inside = active & (tau <= d)
        f = ref.offset_n + a * (10 * s**3 - 15 * s**4 + 6 * s**5)
        df = np.where(inside, a * (30 * s**2 - 60 * s**3 + 30 * s**4) / d, 0.0)
        ddf = np.where(inside, a * (60 * s - 180 * s**2 + 120 * s**3) / d**2, 0.0)
        return f, df, ddf
    if ref.type == 'sine':
        w = 2.0 * math.pi * ref.frequency_hz
        phase = w * np.maximum(tau, 0.0)  # sin(0) = 0: before the start f_d = offset
        sine = np.sin(phase)
        return ref.offset_n + a * sine, np.where(active, a * w * np.cos(phase), 0.0), -a * w * w * sine
    # chirp: instantaneous frequency f0 + (f1 - f0) tau / D up to D, then f1.
    f0, f1, d = ref.frequency_hz, ref.frequency_end_hz, ref.duration_s
    rate = (f1 - f0) / d
    tc = np.clip(tau, 0.0, d)
    beyond = np.maximum(tau - d, 0.0)
    phase = 2.0 * math.pi * (f0 * tc + 0.5 * rate * tc * tc + f1 * beyond)
    dphase = 2.0 * math.pi * np.where(tau <= d, f0 + rate * tc, f1)
    ddphase = np.where(active & (tau <= d), 2.0 * math.pi * rate, 0.0)
    f = ref.offset_n + np.where(active, a * np.sin(phase), 0.0)
    df = np.where(active, a * np.cos(phase) * dphase, 0.0)
    ddf = np.where(active, a * (np.cos(phase) * ddphase - np.sin(phase) * dphase**2), 0.0)
    return f, df, ddf


def sampled(
    ref: ReferenceParams, time_s: npt.ArrayLike, dt_s: float, mode: str = 'secant'
) -> tuple[FloatArray, FloatArray]:
    """(f_d(t), feed-forward rate) for a loop sampled every ``dt_s``; see ``feedforward_rate``."""
    if mode not in FEEDFORWARD_MODES:
        msg = f'feedforward mode {mode!r} is not one of {", ".join(FEEDFORWARD_MODES)}'
        raise ReferenceError(msg)
    t = np.asarray(time_s, dtype=np.float64)
    desired, rate, _ = evaluate(ref, t)
    if mode == 'secant' and ref.type != 'step':
        rate = (evaluate(ref, t + dt_s)[0] - desired) / dt_s
    return desired, rate


def feedforward_rate(
    ref: ReferenceParams, time_s: npt.ArrayLike, dt_s: float, mode: str = 'secant'
) -> FloatArray:
    """Rate of change of f_d (N/s) for the feed-forward of a command held over [t, t + dt].

    ``secant``: (f_d(t + dt) - f_d(t)) / dt, so that an exactly tracked held command moves
    the force by exactly the reference's increment (the sampled form of TTC's theorem).
    ``analytic``: fd_dot(t). A step is never fed forward (its derivative is an impulse), so
    for steps both modes give 0.
    """
    return sampled(ref, time_s, dt_s, mode)[1]
