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
multisine   offset + the sum of ``components`` sines, frequencies log-spaced from frequency
            to frequency_end, each of amplitude amplitude / components (so |f_d - offset|
            <= |amplitude| always), phases uniform in [0, 2 pi) drawn from ``seed``
==========  ==============================================================================

The multisine's frequencies and phases are computed once, in Python, and handed to the kernel
in its parameter vector. Its random phases make f_d jump at the start time (from the offset to
the sum's first value); like a step's, that jump is never fed forward.

``feedforward_rate`` gives the rate the law's feed-forward should use in a sampled loop: the
analytic fd_dot, or the mean slope over the coming hold interval (the "secant"), which is
what a velocity command held for one period must supply for the force to follow f_d exactly.

The maths is one numba kernel per sample (``reference_at``, ``sampled_at``): the offline
simulator evaluates it over arrays, a node (``Reference.sample``) at each stamp, and both get
bit-identical values, which array and scalar NumPy transcendentals would not guarantee.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

from force_control.core.jit import kernel
from force_control.core.vector import CHOICES, pack, slots
from force_control.errors import ForceControlError

FloatArray = npt.NDArray[np.float64]

REFERENCE_TYPES = ('constant', 'step', 'ramp', 'sine', 'chirp', 'min_jerk', 'multisine')
CONSTANT, STEP, RAMP, SINE, CHIRP, MIN_JERK, MULTISINE = range(7)
MAX_COMPONENTS = 16  # sines of a multisine

FEEDFORWARD_MODES = ('secant', 'analytic')


class ReferenceError(ForceControlError, ValueError):
    """An unknown feed-forward mode."""


@dataclass(frozen=True)
class ReferenceParams:
    """A desired-force trajectory (N, s, Hz).

    No defaults and no checks here: the outer_force_controller table (force_control.params)
    holds each one's default and bounds, and force_control.config its cross checks.
    """

    type: str = field(metadata={CHOICES: REFERENCE_TYPES})
    offset_n: float
    amplitude_n: float
    frequency_hz: float
    frequency_end_hz: float
    start_time_s: float
    duration_s: float
    components: int
    seed: int

    @property
    def period_s(self) -> float:
        """Period of the periodic part (s), inf for aperiodic references."""
        if self.type == 'sine' and self.frequency_hz > 0:
            return 1.0 / self.frequency_hz
        return math.inf

    def multisine_components(self) -> tuple[FloatArray, FloatArray]:
        """The multisine's frequencies (Hz, log-spaced) and phases (rad, seeded uniform in [0, 2 pi))."""
        frequencies: FloatArray = np.geomspace(self.frequency_hz, self.frequency_end_hz, self.components)
        phases: FloatArray = np.random.default_rng(self.seed).uniform(0.0, 2.0 * math.pi, self.components)
        return frequencies, phases

    def to_array(self) -> FloatArray:
        """The parameter vector in the kernels' layout."""
        p = pack(self, N_PARAMS)
        if self.type == 'multisine':
            frequencies, phases = self.multisine_components()
            p[P_MS_FREQUENCY : P_MS_FREQUENCY + self.components] = frequencies
            p[P_MS_PHASE : P_MS_PHASE + self.components] = phases
        return p


# The slots of the parameter vector: one per field, in order (force_control.core.vector), then
# the multisine's frequencies and phases.
_SLOT = slots(ReferenceParams)
P_TYPE = _SLOT['type']
P_OFFSET = _SLOT['offset_n']
P_AMPLITUDE = _SLOT['amplitude_n']
P_FREQUENCY = _SLOT['frequency_hz']
P_FREQUENCY_END = _SLOT['frequency_end_hz']
P_START = _SLOT['start_time_s']
P_DURATION = _SLOT['duration_s']
P_COMPONENTS = _SLOT['components']
P_MS_FREQUENCY = len(_SLOT)  # MAX_COMPONENTS slots: the multisine's frequencies (Hz)
P_MS_PHASE = P_MS_FREQUENCY + MAX_COMPONENTS  # MAX_COMPONENTS slots: its phases (rad)
N_PARAMS = P_MS_PHASE + MAX_COMPONENTS


@kernel
def reference_at(p: FloatArray, time_s: float) -> tuple[float, float, float]:
    """(f_d, fd_dot, fd_ddot) at one time (N, N/s, N/s^2)."""
    kind = p[P_TYPE]
    offset = p[P_OFFSET]
    a = p[P_AMPLITUDE]
    d = p[P_DURATION]
    tau = time_s - p[P_START]
    if tau < 0.0 or kind == CONSTANT:
        return float(offset), 0.0, 0.0
    if kind == STEP:
        return float(offset + a), 0.0, 0.0
    if kind == RAMP:
        if tau > d:
            return float(offset + a), 0.0, 0.0
        return float(offset + a * tau / d), float(a / d), 0.0
    if kind == MIN_JERK:
        if tau > d:
            return float(offset + a), 0.0, 0.0
        x = tau / d
        return (
            float(offset + a * (10.0 * x**3 - 15.0 * x**4 + 6.0 * x**5)),
            float(a * (30.0 * x**2 - 60.0 * x**3 + 30.0 * x**4) / d),
            float(a * (60.0 * x - 180.0 * x**2 + 120.0 * x**3) / (d * d)),
        )
    if kind == SINE:
        w = 2.0 * math.pi * p[P_FREQUENCY]
        phase = w * tau
        sine = math.sin(phase)
        return float(offset + a * sine), float(a * w * math.cos(phase)), float(-a * w * w * sine)
    if kind == MULTISINE:
        count = int(p[P_COMPONENTS])
        total = total_rate = total_acceleration = 0.0
        for i in range(count):
            w = 2.0 * math.pi * p[P_MS_FREQUENCY + i]
            phase = w * tau + p[P_MS_PHASE + i]
            sine = math.sin(phase)
            total += sine
            total_rate += w * math.cos(phase)
            total_acceleration -= w * w * sine
        each = a / count
        return float(offset + each * total), float(each * total_rate), float(each * total_acceleration)
    # Chirp: instantaneous frequency f0 + (f1 - f0) tau / D up to D, then f1.
    f0 = p[P_FREQUENCY]
    f1 = p[P_FREQUENCY_END]
    sweep = (f1 - f0) / d
    if tau <= d:
        phase = 2.0 * math.pi * (f0 * tau + 0.5 * sweep * tau * tau)
        rate = 2.0 * math.pi * (f0 + sweep * tau)
        acceleration = 2.0 * math.pi * sweep
    else:
        phase = 2.0 * math.pi * (f0 * d + 0.5 * sweep * d * d + f1 * (tau - d))
        rate = 2.0 * math.pi * f1
        acceleration = 0.0
    sine = math.sin(phase)
    cosine = math.cos(phase)
    return (float(offset + a * sine), float(a * cosine * rate), float(a * (cosine * acceleration - sine * rate * rate)))


@kernel
def sampled_at(p: FloatArray, time_s: float, dt_s: float, secant: bool) -> tuple[float, float]:
    """(f_d(t), the feed-forward rate over [t, t + dt]) at one sample time."""
    desired, rate, _ = reference_at(p, time_s)
    # A step, or a multisine's jump at its start, would be fed forward as an impulse.
    if secant and p[P_TYPE] != STEP and not (p[P_TYPE] == MULTISINE and time_s < p[P_START]):
        rate = (reference_at(p, time_s + dt_s)[0] - desired) / dt_s
    return desired, rate


@kernel
def _evaluate_many(p: FloatArray, times: FloatArray, f: FloatArray, df: FloatArray, ddf: FloatArray) -> None:
    for i in range(times.shape[0]):
        f[i], df[i], ddf[i] = reference_at(p, times[i])


@kernel
def _sampled_many(p: FloatArray, times: FloatArray, dt_s: float, secant: bool, f: FloatArray, rate: FloatArray) -> None:
    for i in range(times.shape[0]):
        f[i], rate[i] = sampled_at(p, times[i], dt_s, secant)


def evaluate(ref: ReferenceParams, time_s: npt.ArrayLike) -> tuple[FloatArray, FloatArray, FloatArray]:
    """(f_d (N), fd_dot (N/s), fd_ddot (N/s^2)) at ``time_s`` (any shape)."""
    t = np.asarray(time_s, dtype=np.float64)
    flat = np.ascontiguousarray(t).reshape(-1)
    f, df, ddf = np.empty_like(flat), np.empty_like(flat), np.empty_like(flat)
    _evaluate_many(ref.to_array(), flat, f, df, ddf)
    return f.reshape(t.shape), df.reshape(t.shape), ddf.reshape(t.shape)


def _check_mode(mode: str) -> None:
    if mode not in FEEDFORWARD_MODES:
        msg = f'feedforward mode {mode!r} is not one of {", ".join(FEEDFORWARD_MODES)}'
        raise ReferenceError(msg)


def sampled(
    ref: ReferenceParams, time_s: npt.ArrayLike, dt_s: float, mode: str = 'secant'
) -> tuple[FloatArray, FloatArray]:
    """(f_d(t), feed-forward rate) for a loop sampled every ``dt_s``; see ``feedforward_rate``."""
    _check_mode(mode)
    t = np.asarray(time_s, dtype=np.float64)
    flat = np.ascontiguousarray(t).reshape(-1)
    f, rate = np.empty_like(flat), np.empty_like(flat)
    _sampled_many(ref.to_array(), flat, dt_s, mode == 'secant', f, rate)
    return f.reshape(t.shape), rate.reshape(t.shape)


class Reference:
    """One reference for a node: ``sample(t)`` per control cycle, the same kernel as offline."""

    def __init__(self, ref: ReferenceParams, dt_s: float, mode: str = 'secant') -> None:
        _check_mode(mode)
        self.params = ref
        self._p = ref.to_array()
        self._dt_s = dt_s
        self._secant = mode == 'secant'

    def sample(self, time_s: float) -> tuple[float, float]:
        """(f_d (N), feed-forward rate (N/s)) at ``time_s``."""
        desired, rate = sampled_at(self._p, float(time_s), self._dt_s, self._secant)
        return float(desired), float(rate)


def feedforward_rate(ref: ReferenceParams, time_s: npt.ArrayLike, dt_s: float, mode: str = 'secant') -> FloatArray:
    """Rate of change of f_d (N/s) for the feed-forward of a command held over [t, t + dt].

    ``secant``: (f_d(t + dt) - f_d(t)) / dt, so that an exactly tracked held command moves
    the force by exactly the reference's increment (the sampled form of TTC's theorem).
    ``analytic``: fd_dot(t). A step is never fed forward (its derivative is an impulse), so
    for steps both modes give 0; nor is a multisine's jump at its start (before the start
    both modes give 0).
    """
    return sampled(ref, time_s, dt_s, mode)[1]
