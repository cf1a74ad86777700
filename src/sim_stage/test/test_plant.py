"""The plant: integration accuracy and order, friction stick-slip, saturation, contact, schedule."""

from __future__ import annotations

import itertools
import math
from dataclasses import replace

import numpy as np
import pytest
from axis_models import ideal_plant, node_sensor

from force_control.errors import ParamsError
from sim_stage.calibration import position_response, position_servo_gain
from sim_stage.models.plant import Plant
from sim_stage.models.plant_params import PlantParams, schedule_from_flat
from sim_stage.stage_config import STAGE, load_stage

K = 86.9
M = 412.0
KV = 30000.0
FRICTION = ideal_plant(
    coulomb_n=8.0,
    stiction_n=12.0,
    viscous_ns_per_m=50.0,
    force_limit_n=5000.0,
    no_load_speed_m_per_s=1.0,
    initial_position_m=0.3 / K,
)


def exact_p_loop(command: float, time_s: float) -> tuple[float, float]:
    """Closed form of m x'' = k_v (u - x') - k x from rest at x = 0 (linear, no friction)."""
    a = np.array([[0.0, 1.0], [-K / M, -KV / M]])
    b = np.array([0.0, KV * command / M])
    w, v = np.linalg.eig(a)
    expm = (v @ np.diag(np.exp(w * time_s)) @ np.linalg.inv(v)).real
    particular = np.linalg.solve(a, b)
    x = expm @ particular - particular
    return float(x[0]), float(x[1])


def run_constant(params: PlantParams, command: float, time_s: float, dt: float) -> Plant:
    plant = Plant(params, dt)
    for _ in range(round(time_s / dt)):
        plant.step(command)
    return plant


def test_rk4_is_fourth_order_and_exact_to_1e_12_at_1_ms_without_friction() -> None:
    params = ideal_plant(initial_position_m=0.0)  # in contact from the start: linear dynamics
    exact_x, exact_v = exact_p_loop(0.01, 0.2)
    errors = []
    for dt in (8e-3, 4e-3, 2e-3):
        plant = run_constant(params, 0.01, 0.2, dt)
        errors.append(abs(plant.velocity_m_per_s - exact_v))
    ratios = [a / b for a, b in itertools.pairwise(errors)]
    assert all(12 < r < 24 for r in ratios), ratios  # 2^4 = 16 per halving
    plant = run_constant(params, 0.01, 0.2, 1e-3)
    assert abs(plant.velocity_m_per_s - exact_v) < 1e-12
    assert abs(plant.position_m - exact_x) < 1e-12


def sine_run(params: PlantParams) -> np.ndarray:
    plant = Plant(params, 1e-3)
    forces = []
    for n in range(3000):
        plant.step(0.01 * math.sin(2 * math.pi * 2.0 * n * 1e-3))
        forces.append(plant.contact_force_n())
    return np.array(forces)


def test_with_stick_slip_friction_1_ms_steps_are_within_the_sensor_resolution_and_converge() -> None:
    reference = sine_run(replace(FRICTION, substeps=512))
    error_1 = np.abs(sine_run(FRICTION) - reference).max()
    error_64 = np.abs(sine_run(replace(FRICTION, substeps=64)) - reference).max()
    assert error_1 < node_sensor().resolution_n
    assert error_64 < error_1 / 10


def test_axis_sticks_below_break_away_and_slips_above_it() -> None:
    params = replace(FRICTION, initial_position_m=0.0)
    stuck = run_constant(params, 11.0 / KV, 0.5, 1e-3)  # servo pushes 11 N < 12 N stiction
    assert stuck.position_m == 0.0
    assert stuck.velocity_m_per_s == 0.0
    moving = run_constant(params, 13.0 / KV, 0.5, 1e-3)
    assert moving.position_m > 0.0


def test_sliding_friction_leaves_a_velocity_error_of_coulomb_over_kv() -> None:
    params = replace(FRICTION, stiffness_n_per_m=0.0, viscous_ns_per_m=0.0)
    plant = run_constant(params, 0.05, 1.0, 1e-3)
    assert 0.05 - plant.velocity_m_per_s == pytest.approx(8.0 / KV, rel=1e-3)


def test_torque_speed_line_limits_acceleration_and_top_speed() -> None:
    params = ideal_plant(force_limit_n=1000.0, no_load_speed_m_per_s=0.5, stiffness_n_per_m=0.0)
    plant = run_constant(params, 10.0, 1e-3, 1e-3)  # huge demand: saturated from rest
    assert plant.velocity_m_per_s == pytest.approx(1000.0 / M * 1e-3, rel=0.01)
    plant = run_constant(params, 10.0, 20.0, 1e-3)
    assert plant.velocity_m_per_s == pytest.approx(0.5, rel=1e-3)  # the no-load speed


def test_command_limit_clips_the_velocity_reference() -> None:
    params = ideal_plant(command_limit_m_per_s=0.1, stiffness_n_per_m=0.0, inner_loop='exact')
    plant = run_constant(params, 3.0, 0.1, 1e-3)
    assert plant.velocity_m_per_s == 0.1


def test_exact_loop_moves_by_command_times_dt() -> None:
    plant = run_constant(ideal_plant(inner_loop='exact'), 0.02, 0.5, 1e-3)
    assert plant.position_m == pytest.approx(0.01, abs=1e-15)


def test_contact_is_a_unilateral_linear_spring() -> None:
    for position, force in ((-0.01, 0.0), (0.0, 0.0), (0.01, 0.869)):
        plant = Plant(ideal_plant(initial_position_m=position))
        assert plant.contact_force_n() == pytest.approx(force)


def test_non_backdrivable_axis_ignores_the_contact_force() -> None:
    stiff = replace(ideal_plant(stiffness_n_per_m=1e6, initial_position_m=0.0), backdrivable=False)
    free = ideal_plant(stiffness_n_per_m=0.0, initial_position_m=0.0)
    a = run_constant(stiff, 0.01, 0.1, 1e-3)
    b = run_constant(free, 0.01, 0.1, 1e-3)
    assert a.position_m == b.position_m
    pushed = run_constant(replace(stiff, backdrivable=True), 0.01, 0.1, 1e-3)
    assert pushed.position_m < a.position_m


def test_stiffness_schedule_steps_in_time() -> None:
    params = ideal_plant(stiffness_n_per_m=100.0, stiffness_schedule=((1.0, 200.0), (2.0, 50.0)))
    np.testing.assert_array_equal(params.stiffness_at([0.0, 0.999, 1.0, 1.5, 2.0, 9.0]), [100, 100, 200, 200, 50, 50])
    plant = Plant(replace(params, initial_position_m=0.001, inner_loop='exact'))
    for _ in range(1000):
        plant.step(0.0)
    assert plant.contact_force_n() == pytest.approx(0.2)
    assert schedule_from_flat([1.0, 200.0, 2.0, 50.0]) == ((1.0, 200.0), (2.0, 50.0))


def test_pi_loop_removes_the_coulomb_velocity_error() -> None:
    params = replace(FRICTION, inner_loop='pi', k_i_n_per_m=3e5, stiffness_n_per_m=0.0, viscous_ns_per_m=0.0)
    plant = run_constant(params, 0.05, 3.0, 1e-3)
    assert plant.velocity_m_per_s == pytest.approx(0.05, rel=1e-5)


@pytest.mark.parametrize(
    ('changes', 'named'),
    [
        ({'inner_loop': 'pid'}, 'inner_loop'),
        ({'mass_kg': 0.0}, 'mass_kg'),
        ({'coulomb_n': 5.0, 'stiction_n': 4.0}, 'stiction_n'),
        ({'substeps': 0}, 'substeps'),
        ({'stiffness_schedule': [2.0, 1.0, 1.0, 1.0]}, 'stiffness_schedule'),
        ({'stiffness_schedule': [1.0, -1.0]}, 'stiffness_schedule'),
        ({'k_v_ns_per_m': math.nan}, 'k_v_ns_per_m'),
    ],
)
def test_invalid_plant_params_are_rejected_with_the_name(changes: dict[str, object], named: str) -> None:
    """The table's rows (bounds, choices) and its cross checks (check_plant) refuse them."""
    with pytest.raises(ParamsError, match=named):
        STAGE.build(changes)


def test_odd_length_flat_schedule_is_rejected() -> None:
    with pytest.raises(ParamsError, match='pairs'):
        schedule_from_flat([1.0, 2.0, 3.0])


def test_an_exact_position_servo_on_its_ramp_follows_the_set_points_exactly() -> None:
    plant = Plant(ideal_plant(inner_loop='exact', servo_interface='position', k_p_per_s=62.9), 1e-3)
    for n in range(1, 200):
        setpoint = 1e-3 * math.sin(0.05 * n)
        plant.step(setpoint)
        assert plant.position_m == pytest.approx(setpoint, abs=1e-15)
        assert plant.setpoint_m == setpoint and plant.rest_command() == setpoint


@pytest.mark.parametrize('frequency_hz', [0.5, 2.0, 10.0, 20.0])
def test_the_position_servo_has_the_closed_loop_response_of_its_model(frequency_hz: float) -> None:
    """Off the surface, friction-free: |X/X_r| of the simulated servo is a (s + k_p) / (s^2 + a s + a k_p)."""
    stage = load_stage(overrides={'coulomb_n': 0.0, 'stiction_n': 0.0, 'viscous_ns_per_m': 0.0})
    model = abs(position_response(KV, M, stage.plant.k_p_per_s, frequency_hz))
    # The set-points are a 1 kHz staircase of the sine, ramped between: 1e-3 of a period at 20 Hz.
    assert position_servo_gain(stage, frequency_hz) == pytest.approx(model, rel=5e-3)


def test_a_velocity_servo_is_unchanged_by_a_position_gain() -> None:
    velocity = run_constant(ideal_plant(), 0.01, 0.2, 1e-3)
    with_gain = run_constant(ideal_plant(k_p_per_s=62.9), 0.01, 0.2, 1e-3)
    assert (velocity.position_m, velocity.velocity_m_per_s) == (with_gain.position_m, with_gain.velocity_m_per_s)
