"""The simulated force sensor: latency, bias, noise, an optional low-pass, a 16-bit converter, and dropouts.

A measurement of sample n is the true contact force of sample ``n - latency_samples`` plus the
bias and Gaussian noise, through a first-order low-pass of time constant ``lowpass_samples``
if one is set (a cell's own filter, before its converter: ``y_n = y_n-1 + a (x_n - y_n-1)``,
``a = 1 - exp(-1 / lowpass_samples)``, starting at the first sample's value), quantised to the
converter's step ``2 range / 2**bits`` (code times step, two's complement, clipped at the
rails, so an over-range force reads as the rail), or NaN when the sample drops out (the filter
runs on through a dropout: it is the transport that loses the sample). Noise and dropouts
come from two independent streams of one seeded generator, drawn in blocks: the n-th
measurement is the same whatever the block size, so the single-step ``Sensor`` and the
vectorised simulator see identical numbers.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from force_control.core.jit import kernel

FloatArray = npt.NDArray[np.float64]

# Layout of the float64 parameter vector handed to the kernel.
P_NOISE_STD = 0
P_BIAS = 1
P_RANGE = 2
P_STEP = 3
P_LATENCY = 4
P_DROPOUT = 5
P_LOWPASS = 6  # the filter's a; 1: no filter
N_PARAMS = 7

MAX_LATENCY_SAMPLES = 100
# The history a sensor keeps: a ring of MAX_LATENCY_SAMPLES + 1 true forces, then the filter's state.
HISTORY_SIZE = MAX_LATENCY_SAMPLES + 2
_BLOCK = 4096


@dataclass(frozen=True)
class SensorParams:
    """Force sensor model (SI units).

    No defaults and no checks here: the simulators' tables (sim_stage.params, sim_stage.arm.params)
    hold each one's default, bounds and unit."""

    noise_std_n: float
    bias_n: float
    range_n: float
    bits: int
    latency_samples: int
    dropout_probability: float
    seed: int
    lowpass_samples: float  # the low-pass's time constant in samples; 0: none

    @property
    def resolution_n(self) -> float:
        """Converter step (N); 0 means no quantisation (bits = 0)."""
        return 2.0 * self.range_n / 2**self.bits if self.bits else 0.0

    def to_array(self) -> FloatArray:
        p = np.zeros(N_PARAMS)
        p[P_NOISE_STD] = self.noise_std_n
        p[P_BIAS] = self.bias_n
        p[P_RANGE] = self.range_n
        p[P_STEP] = self.resolution_n
        p[P_LATENCY] = self.latency_samples
        p[P_DROPOUT] = self.dropout_probability
        p[P_LOWPASS] = 1.0 - math.exp(-1.0 / self.lowpass_samples) if self.lowpass_samples > 0 else 1.0
        return p


def lowpass_samples(cutoff_hz: float, rate_hz: float) -> float:
    """The time constant in samples of a first-order low-pass of ``cutoff_hz`` sampled at
    ``rate_hz``, rate / (2 pi cutoff); 0 (no filter) for a cut-off of 0."""
    return rate_hz / (2.0 * math.pi * cutoff_hz) if cutoff_hz > 0 else 0.0


class SensorStreams:
    """The seeded random numbers of one sensor: standard normals and uniforms, in blocks."""

    def __init__(self, seed: int) -> None:
        noise_seed, dropout_seed = np.random.SeedSequence(seed).spawn(2)
        self._noise = np.random.Generator(np.random.PCG64(noise_seed))
        self._dropout = np.random.Generator(np.random.PCG64(dropout_seed))

    def draw(self, count: int) -> tuple[FloatArray, FloatArray]:
        """The next ``count`` standard normals (noise) and uniforms in [0, 1) (dropouts)."""
        return self._noise.standard_normal(count), self._dropout.random(count)


@kernel
def quantise(p: FloatArray, force_n: float) -> float:
    """The converter reading for ``force_n`` (N): nearest code, clipped to the rails."""
    step = p[P_STEP]
    if step <= 0.0:
        return float(min(max(force_n, -p[P_RANGE]), p[P_RANGE]))
    top = round(p[P_RANGE] / step)
    code = min(max(round(force_n / step), -top), top - 1.0)
    return float(code * step)


@kernel
def sensor_measure(
    p: FloatArray, history: FloatArray, n: int, true_force_n: float, normal: float, uniform: float
) -> float:
    """Measurement of sample ``n`` (N), or NaN for a dropout.

    ``history`` (HISTORY_SIZE, owned by the caller) is a ring buffer of true forces, then the
    low-pass's state: this stores ``true_force_n`` at slot n and reads slot ``n - latency`` (the
    first samples see the oldest force available, i.e. sample 0).
    """
    ring = history.shape[0] - 1
    history[n % ring] = true_force_n
    delayed = max(n - int(p[P_LATENCY]), 0)
    value = history[delayed % ring] + p[P_BIAS] + p[P_NOISE_STD] * normal
    if p[P_LOWPASS] < 1.0:
        history[ring] = value if n == 0 else history[ring] + p[P_LOWPASS] * (value - history[ring])
        value = history[ring]
    if uniform < p[P_DROPOUT]:
        return math.nan
    return quantise(p, value)


class Sensor:
    """The single-step sensor: ``measure(true force)`` once per sample."""

    def __init__(self, params: SensorParams) -> None:
        self.params = params
        self._p = params.to_array()
        self.reset()

    def reset(self) -> None:
        """Restart the sample counter, the latency line and the random streams."""
        self._streams = SensorStreams(self.params.seed)
        self._history = np.zeros(HISTORY_SIZE)
        self._normals: list[float] = []
        self._uniforms: list[float] = []
        self.samples = 0

    def set_params(self, params: SensorParams) -> None:
        """Swap in new noise/bias/range values; the random streams continue."""
        self.params = params
        self._p = params.to_array()

    def measure(self, true_force_n: float) -> float:
        """The reading (N) for this sample's true force, NaN if the sample dropped out."""
        index = self.samples % _BLOCK
        if index == 0:
            # As lists: a sample takes Python floats from them, not NumPy scalars (cheaper to
            # index, and to hand to the compiled kernel).
            normals, uniforms = self._streams.draw(_BLOCK)
            self._normals, self._uniforms = normals.tolist(), uniforms.tolist()
        value = sensor_measure(
            self._p,
            self._history,
            self.samples,
            float(true_force_n),
            self._normals[index],
            self._uniforms[index],
        )
        self.samples += 1
        return float(value)
