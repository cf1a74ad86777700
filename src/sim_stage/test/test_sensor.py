"""The sensor: converter step and rails, bias, noise, latency, dropouts, seeded streams."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
from axis_models import node_sensor, scenario_of

from force_control.errors import ParamsError
from sim_stage.models.sensor import Sensor, SensorParams, SensorStreams
from sim_stage.stage_config import STAGE

QUIET = node_sensor(noise_std_n=0.0)


def readings(params: SensorParams, forces: list[float] | np.ndarray) -> np.ndarray:
    sensor = Sensor(params)
    return np.array([sensor.measure(f) for f in forces])


def test_16_bit_over_plus_minus_2_n_quantises_to_61_micronewton_steps() -> None:
    step = 4.0 / 2**16
    assert QUIET.resolution_n == step
    values = readings(QUIET, np.linspace(-1.5, 1.5, 1001))
    codes = values / step
    np.testing.assert_allclose(codes, np.round(codes), atol=1e-9)
    assert np.abs(values - np.linspace(-1.5, 1.5, 1001)).max() <= step / 2 + 1e-15


def test_over_range_reads_as_the_rail() -> None:
    step = QUIET.resolution_n
    assert readings(QUIET, [5.0, -5.0]).tolist() == [2.0 - step, -2.0]


def test_bias_adds_and_noise_has_the_configured_deviation() -> None:
    biased = readings(replace(QUIET, bias_n=0.01, bits=0), [0.3])
    assert biased[0] == pytest.approx(0.31)
    noisy = readings(node_sensor(noise_std_n=1e-3, bits=0, seed=3), np.zeros(20000))
    assert noisy.std() == pytest.approx(1e-3, rel=0.03)
    assert abs(noisy.mean()) < 5e-5


def test_latency_delays_the_reading_by_whole_samples() -> None:
    forces = np.arange(10) * 0.1
    delayed = readings(replace(QUIET, latency_samples=3, bits=0), forces)
    np.testing.assert_allclose(delayed[3:], forces[:-3])
    np.testing.assert_allclose(delayed[:3], 0.0)


def test_dropouts_are_nan_at_the_configured_rate() -> None:
    values = readings(replace(QUIET, dropout_probability=0.2, seed=5), np.full(20000, 0.3))
    assert np.isnan(values).mean() == pytest.approx(0.2, abs=0.01)


def test_same_seed_same_readings_and_other_seed_other_readings() -> None:
    params = node_sensor(noise_std_n=1e-3, dropout_probability=0.1, seed=11)
    forces = np.full(5000, 0.3)
    a, b = readings(params, forces), readings(params, forces)
    np.testing.assert_array_equal(a, b)
    c = readings(replace(params, seed=12), forces)
    assert not np.array_equal(np.nan_to_num(a), np.nan_to_num(c))


def test_streams_do_not_depend_on_the_block_size() -> None:
    one = SensorStreams(7)
    whole_normals, whole_uniforms = one.draw(10000)
    other = SensorStreams(7)
    parts = [other.draw(n) for n in (1, 999, 4096, 4904)]
    np.testing.assert_array_equal(whole_normals, np.concatenate([p[0] for p in parts]))
    np.testing.assert_array_equal(whole_uniforms, np.concatenate([p[1] for p in parts]))


def test_reset_replays_the_same_stream() -> None:
    sensor = Sensor(node_sensor(noise_std_n=1e-3, seed=2))
    first = [sensor.measure(0.3) for _ in range(10)]
    sensor.reset()
    assert [sensor.measure(0.3) for _ in range(10)] == first


@pytest.mark.parametrize(
    ('changes', 'named'),
    [
        ({'sensor.noise_std_n': -1.0}, 'noise_std_n'),
        ({'sensor.bits': 40}, 'bits'),
        ({'sensor.latency_samples': 1000}, 'latency'),
        ({'sensor.dropout_probability': 1.5}, 'dropout'),
        ({'sensor.range_n': math.nan}, 'range_n'),
    ],
)
def test_invalid_sensor_params_are_rejected_with_the_name(changes: dict[str, object], named: str) -> None:
    """The table's rows refuse them (the model's dataclass has no checks of its own)."""
    with pytest.raises(ParamsError, match=named):
        STAGE.build(changes)


def test_the_low_pass_is_the_same_in_the_step_by_step_sensor_and_the_compiled_simulator() -> None:
    """sensor.lowpass_hz on the stage: the offline simulator's compiled loop and the single-step
    Sensor filter alike, and the filtered reading is smoother than the raw one."""
    from dataclasses import replace

    from force_control.config import DEFAULTS
    from sim_stage.models.sensor import lowpass_samples
    from sim_stage.offline import simulate
    from sim_stage.stepwise import simulate_stepwise

    raw = scenario_of(law=DEFAULTS.law, reference=DEFAULTS.reference, duration_s=0.5)
    filtered = replace(raw, sensor=replace(raw.sensor, noise_std_n=0.01, lowpass_samples=lowpass_samples(50.0, 1000.0)))
    compiled, stepwise = simulate([filtered]), simulate_stepwise(filtered)
    assert np.array_equal(compiled.measured_n, stepwise.measured_n, equal_nan=True)
    noisy = simulate([replace(filtered, sensor=replace(filtered.sensor, lowpass_samples=0.0))])
    assert np.std(np.diff(compiled.measured_n[0])) < 0.5 * np.std(np.diff(noisy.measured_n[0]))
