"""The stage's parameter table and params files: defaults and every kind of bad value (the
controller's, and the tables' machinery, are the product's: src/force_control/test/test_params.py)."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from conftest import CONFIG
from force_control.config import load_controller
from force_control.errors import ParamsError
from force_control.params import CONTROLLER_PARAMS
from force_control.paramspec import markdown_table
from sim_stage.params import STAGE_PARAMS
from sim_stage.stage_config import load_stage


def write(tmp_path: Path, text: str) -> Path:
    path = tmp_path / 'params.yaml'
    path.write_text(text, encoding='utf-8')
    return path


def test_shipped_config_files_are_valid() -> None:
    for path in sorted(CONFIG.glob('*.yaml')):
        load_stage([path])
        load_controller([path])  # sine_test.yaml sets both nodes


@pytest.mark.parametrize(
    ('body', 'expected'),
    [
        ('sim_stage:\n  ros__parameters:\n    mass_kg: 0.0\n', "'mass_kg' = 0.0 is out of range"),
        ('sim_stage:\n  ros__parameters:\n    inner_loop: pid\n', "'inner_loop' = 'pid' is not one of"),
        ('sim_stage:\n  ros__parameters:\n    sensor.bits: 16.5\n', "'sensor.bits' = 16.5 is not an integer"),
        ('sim_stage:\n  ros__parameters:\n    backdrivable: 1\n', "'backdrivable' = 1 is not true or false"),
        ('sim_stage:\n  ros__parameters:\n    stiffness_schedule: [1.0]\n', 'must hold pairs'),
        (
            'sim_stage:\n  ros__parameters:\n    coulomb_n: 2.0\n    stiction_n: 1.0\n',
            'stiction_n = 1.0 must be >= coulomb_n',
        ),
        (
            'sim_stage:\n  ros__parameters:\n    initial_force_n: 0.3\n    initial_gap_m: 0.001\n',
            'both pressing and off the surface',
        ),
    ],
)
def test_bad_stage_params_files_name_the_key(tmp_path: Path, body: str, expected: str) -> None:
    with pytest.raises(ParamsError, match=expected):
        load_stage([write(tmp_path, body)])


def test_every_parameter_default_passes_its_own_check() -> None:
    for spec in STAGE_PARAMS:
        assert spec.check(spec.default) == spec.default
        assert spec.doc


def test_markdown_table_lists_every_parameter_with_its_range() -> None:
    table = markdown_table(STAGE_PARAMS)
    for spec in STAGE_PARAMS:
        assert f'`{spec.name}`' in table


def test_initial_force_places_the_stage_in_contact_at_rest() -> None:
    stage = load_stage(overrides={'initial_force_n': 0.3})
    assert stage.plant.initial_position_m == pytest.approx(0.3 / 86.9)
    off = load_stage(overrides={'initial_gap_m': 0.001})
    assert off.plant.initial_position_m == -0.001
    assert math.isclose(load_stage().plant.initial_position_m, 0.0)


def test_the_offline_scenario_refuses_a_controller_the_stages_servo_cannot_take_naming_both_sides() -> None:
    twist_stage = load_stage(overrides={'servo_interface': 'twist', 'twist.frame_id': 'tool0'})
    with pytest.raises(ParamsError, match=r"command_interface 'velocity' .* servo_interface is 'twist'"):
        twist_stage.scenario(load_controller(), 1.0)
    other_frame = load_controller(overrides={'command_interface': 'twist', 'twist.frame_id': 'ft_sensor'})
    with pytest.raises(ParamsError, match=r"frame 'ft_sensor' but the stage takes them in 'tool0'"):
        twist_stage.scenario(other_frame, 1.0)
    tilted = load_controller(
        overrides={'command_interface': 'twist', 'twist.frame_id': 'tool0', 'twist.axis': [0.0, 0.6, 0.8]}
    )
    assert twist_stage.scenario(tilted, 1.0).servo_gain == pytest.approx(0.8)  # the axes' cosine


def test_the_stage_file_tells_the_controller_the_stages_own_servo_and_environment() -> None:
    """The product knows nothing of the simulated servo or its environment; config/jhu_stage.yaml
    tells the controller (servo.*, for the PI check of k_f; gamma) exactly what the stage is."""
    from force_control.paramspec import load

    stage = load_stage([CONFIG / 'jhu_stage.yaml']).plant
    told = load(CONTROLLER_PARAMS, 'outer_force_controller', [CONFIG / 'jhu_stage.yaml'])
    assert told['servo.inner_loop'] == stage.inner_loop
    assert (told['servo.mass_kg'], told['servo.k_v_ns_per_m']) == (stage.mass_kg, stage.k_v_ns_per_m)
    assert (told['servo.k_i_n_per_m'], told['servo.backdrivable']) == (stage.k_i_n_per_m, stage.backdrivable)
    assert told['gamma'] == told['gamma_hat_initial'] == 1.0 / stage.stiffness_n_per_m
    assert told['sensor_range_n'] == load_stage([CONFIG / 'jhu_stage.yaml']).sensor.range_n
    defaults = {spec.name: spec.default for spec in CONTROLLER_PARAMS}
    assert (
        defaults['servo.inner_loop'] == 'unknown' and defaults['servo.mass_kg'] == defaults['servo.k_v_ns_per_m'] == 0
    )
    assert defaults['gamma'] == 0.0 and defaults['gamma_hat_initial'] == defaults['gamma_min']
