"""The vectorised simulator runs the same maths and timing as the single-step API."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from axis_models import ideal_plant, node_sensor, scenario_of

from force_control.config import DEFAULTS
from force_control.core.laws import FLAG_BLENDING
from force_control.core.safety import StopReason
from sim_stage.offline import simulate
from sim_stage.scenario import SimulationError
from sim_stage.stepwise import simulate_stepwise

K = 86.9
STAGE = ideal_plant(
    coulomb_n=8.0,
    stiction_n=12.0,
    viscous_ns_per_m=50.0,
    force_limit_n=5000.0,
    no_load_speed_m_per_s=1.0,
    initial_position_m=0.3 / K,
)
SINE = replace(DEFAULTS.reference, type='sine', offset_n=0.3, amplitude_n=0.2, frequency_hz=1.0)

RIDE_THROUGH = 'ttca, dropouts: stale stops shorter than stale_resume ride through, a longer one latches'
SCENARIOS = [
    scenario_of(
        law=replace(DEFAULTS.law, controller='ttca', gamma_hat_initial=0.02),
        reference=SINE,
        plant=STAGE,
        duration_s=3.0,
        label='ttca, friction, noise',
    ),
    scenario_of(
        law=replace(DEFAULTS.law, controller='spr'),
        reference=replace(SINE, frequency_hz=3.0),
        plant=replace(STAGE, inner_loop='pi', k_i_n_per_m=2e5),
        sensor=node_sensor(latency_samples=3, dropout_probability=0.05, seed=9),
        duration_s=3.0,
        label='spr, PI loop, latency, dropouts',
    ),
    scenario_of(
        law=replace(DEFAULTS.law, controller='ttc'),
        reference=replace(DEFAULTS.reference, type='step', offset_n=0.0, amplitude_n=0.5, start_time_s=0.2),
        plant=replace(STAGE, initial_position_m=-0.001, stiffness_schedule=((1.5, 300.0),)),
        sensor=node_sensor(bias_n=0.01, seed=4),
        duration_s=3.0,
        label='ttc, off the surface, stiffness step, bias',
    ),
    scenario_of(
        law=replace(DEFAULTS.law, controller='ttca'),
        reference=replace(DEFAULTS.reference, type='chirp', duration_s=2.0),
        plant=replace(STAGE, inner_loop='exact'),
        duration_s=3.0,
        feedforward='analytic',
        label='ttca, exact loop, chirp, analytic feed-forward',
    ),
    scenario_of(
        law=replace(DEFAULTS.law, controller='ttc'),
        reference=replace(
            DEFAULTS.reference, type='ramp', offset_n=0.3, amplitude_n=1.5, start_time_s=0.5, duration_s=1.0
        ),
        plant=STAGE,
        duration_s=3.0,
        label='ttc, ramp past the force limit: over-force stop',
    ),
    scenario_of(
        law=replace(DEFAULTS.law, controller='spr'),
        reference=SINE,
        plant=STAGE,
        sensor=node_sensor(dropout_probability=0.3, seed=2),
        limits=replace(DEFAULTS.limits, sensor_timeout_ns=3_000_000),
        duration_s=3.0,
        label='spr, dropouts longer than the sensor timeout: stale stop',
    ),
    scenario_of(
        law=replace(DEFAULTS.law, controller='ttca', gamma_hat_initial=0.02),
        reference=SINE,
        plant=STAGE,
        sensor=node_sensor(dropout_probability=0.3, seed=2),
        limits=replace(DEFAULTS.limits, sensor_timeout_ns=3_000_000, stale_resume_ns=6_000_000),
        duration_s=3.0,
        label=RIDE_THROUGH,
    ),
    scenario_of(
        law=replace(DEFAULTS.law, controller='ttc'),
        reference=SINE,
        plant=replace(STAGE, servo_interface='position'),
        command=replace(DEFAULTS.command, interface='position'),
        sensor=node_sensor(dropout_probability=0.3, seed=5),
        limits=replace(DEFAULTS.limits, sensor_timeout_ns=3_000_000, stale_resume_ns=1_000_000_000),
        duration_s=3.0,
        label='ttc on a position servo, every stale stop ridden through',
    ),
]


def test_batch_and_stepwise_trajectories_agree_to_1e_9() -> None:
    batch = simulate(SCENARIOS)
    for i, scenario in enumerate(SCENARIOS):
        single = simulate_stepwise(scenario)
        for name in (
            'force_n',
            'command_m_per_s',
            'gamma_hat',
            'position_m',
            'velocity_m_per_s',
            'effort_n',
            'velocity_reference_m_per_s',
            'stiffness_n_per_m',
        ):
            a = getattr(batch, name)[i]
            b = getattr(single, name)[0]
            assert np.max(np.abs(a - b)) <= 1e-9, (scenario.label, name)
        np.testing.assert_array_equal(np.isnan(batch.measured_n[i]), np.isnan(single.measured_n[0]))
        np.testing.assert_array_equal(batch.flags[i], single.flags[0])
        np.testing.assert_array_equal(batch.stop[i], single.stop[0])


@pytest.mark.parametrize(
    ('label', 'reason'),
    [
        ('ttc, ramp past the force limit: over-force stop', StopReason.OVER_FORCE),
        ('spr, dropouts longer than the sensor timeout: stale stop', StopReason.STALE),
    ],
)
def test_offline_runs_latch_the_safe_stop_where_the_controller_core_would(label: str, reason: StopReason) -> None:
    i = next(i for i, s in enumerate(SCENARIOS) if s.label == label)
    tr = simulate([SCENARIOS[i]])
    stop = tr.stop[0]
    first = int(np.argmax(stop != 0))
    assert stop[first] == reason and np.all(stop[first:] == reason), 'latched: no reset offline'
    assert np.all(tr.command_m_per_s[0, first:] == 0.0)
    assert np.all(stop[:first] == 0) and np.any(tr.command_m_per_s[0, :first] != 0.0)
    if reason == StopReason.OVER_FORCE:
        assert abs(tr.measured_n[0, first]) > DEFAULTS.limits.force_limit_n >= abs(tr.measured_n[0, first - 1])


def test_a_short_stale_stop_rides_through_with_the_gap_taken_out_of_the_reference() -> None:
    scenario = next(s for s in SCENARIOS if s.label == RIDE_THROUGH)
    tr = simulate([scenario])
    stop, measured = tr.stop[0], tr.measured_n[0]
    dt_ns, timeout, resume = scenario.dt_ns, scenario.limits.sensor_timeout_ns, scenario.limits.stale_resume_ns
    served = np.flatnonzero(~np.isnan(measured))
    gaps = np.diff(served) * dt_ns  # from a served sample to the next
    latching = gaps - dt_ns > timeout  # a dropped sample saw the timeout pass
    assert latching.sum() >= 3, 'the seed gives stale stops to ride through'
    ends = served[1:][latching]  # the sample that ends each stale stop
    ridden = gaps[latching] <= resume
    assert ridden[0] and not ridden.all(), 'both kinds, a short one first'
    latched = ends[int(np.argmin(ridden))]
    for end, ride in zip(ends, ridden, strict=True):
        if end > latched:
            break
        assert stop[end - 1] == StopReason.STALE
        assert (stop[end] == 0) == bool(ride)
    assert np.all(stop[latched:] == StopReason.STALE), 'a gap longer than stale_resume latches for good'
    # Each ride-through delays the reference by its gap less one period: f_d(t - gap) from then on.
    plain = simulate([replace(scenario, limits=replace(scenario.limits, stale_resume_ns=0))])
    first, upto = ends[0], ends[1]  # until the next stop
    lag = (gaps[latching][0] // dt_ns) - 1
    np.testing.assert_array_equal(tr.desired_n[0, first:upto], plain.desired_n[0, first - lag : upto - lag])
    # The estimate is kept across it, and the feed-forward starts from the rest the arm was held at.
    assert tr.gamma_hat[0, first] == tr.gamma_hat[0, first - 1] != scenario.law.gamma_hat_initial
    assert tr.flags[0, first] & FLAG_BLENDING


def test_scenarios_in_one_batch_do_not_influence_each_other() -> None:
    together = simulate(SCENARIOS)
    alone = simulate([SCENARIOS[2]])
    np.testing.assert_array_equal(together.force_n[2], alone.force_n[0])


def test_command_computed_from_sample_n_is_applied_over_n_to_n_plus_1() -> None:
    scenario = scenario_of(
        law=replace(DEFAULTS.law, controller='spr', k_f=0.5),
        reference=SINE,
        plant=ideal_plant(inner_loop='exact', initial_position_m=0.3 / K),
        sensor=node_sensor(noise_std_n=0.0, bits=0),
        duration_s=0.5,
    )
    tr = simulate([scenario])
    dt = scenario.dt_s
    np.testing.assert_allclose(np.diff(tr.position_m[0]), tr.command_m_per_s[0, :-1] * dt, atol=1e-15)
    np.testing.assert_allclose(tr.command_m_per_s[0], -0.5 * (tr.measured_n[0] - tr.desired_n[0]), atol=1e-15)


def test_a_dropped_sample_holds_the_previous_command() -> None:
    scenario = replace(SCENARIOS[1])
    tr = simulate([scenario])
    dropped = np.nonzero(np.isnan(tr.measured_n[0]))[0]
    dropped = dropped[dropped > 0]
    assert dropped.size > 10
    np.testing.assert_array_equal(tr.command_m_per_s[0, dropped], tr.command_m_per_s[0, dropped - 1])


def test_progress_is_reported_per_chunk() -> None:
    calls: list[tuple[int, int]] = []
    simulate(SCENARIOS[:1], progress=lambda done, total, _: calls.append((done, total)), chunk_s=1.0)
    assert calls == [(1000, 3000), (2000, 3000), (3000, 3000)]


def test_mixed_time_steps_are_rejected() -> None:
    with pytest.raises(SimulationError, match='share dt_s'):
        simulate([SCENARIOS[0], replace(SCENARIOS[0], dt_s=2e-3)])
