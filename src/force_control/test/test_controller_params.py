"""The controller's parameter table and the tables' machinery (force_control.paramspec): params
files, overlays, every kind of bad value, and the values the ROS tools' typing sends."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import pytest
import yaml
from hypothesis import given
from hypothesis import strategies as st

from force_control.config import CONTROLLER, load_controller
from force_control.core.controller import ControllerConfig
from force_control.errors import ParamsError
from force_control.params import CONTROLLER_PARAMS
from force_control.paramspec import construct, gpl_yaml, markdown_table, read_params_file

CONFIG = Path(__file__).resolve().parents[1] / 'config'  # the package's own, as installed
ROWS = {spec.name: spec for spec in CONTROLLER_PARAMS}
DEFAULT_VALUES = {spec.name: spec.default for spec in CONTROLLER_PARAMS}


def write(tmp_path: Path, text: str) -> Path:
    path = tmp_path / 'params.yaml'
    path.write_text(text, encoding='utf-8')
    return path


def test_later_files_override_earlier_ones_and_wildcard_applies(tmp_path: Path) -> None:
    a = write(
        tmp_path,
        '/**:\n  ros__parameters:\n    k_f: 0.1\nouter_force_controller:\n'
        '  ros__parameters:\n    controller: spr\n    reference:\n      frequency_hz: 2.0\n',
    )
    b = tmp_path / 'b.yaml'
    b.write_text('outer_force_controller:\n  ros__parameters:\n    controller: ttc\n', encoding='utf-8')
    config = load_controller([a, b])
    assert config.law.controller == 'ttc'
    assert config.law.k_f == 0.1
    assert config.reference.frequency_hz == 2.0  # nested keys flatten to reference.frequency_hz


def test_the_packages_params_files_are_valid() -> None:
    files = sorted(CONFIG.glob('*.yaml'))
    assert {p.name for p in files} >= {'outer_force_controller.yaml', 'arm_velocity.yaml'}
    for path in files:
        load_controller([path])


@pytest.mark.parametrize(
    ('body', 'expected'),
    [
        ('outer_force_controller:\n  ros__parameters:\n    k_ff: 0.5\n', "unknown parameter 'k_ff'"),
        (
            'outer_force_controller:\n  ros__parameters:\n    k_f: -0.5\n',
            r"'k_f' = -0.5 is out of range: expected a finite number in \[1e-09, 100\]",
        ),
        (
            'outer_force_controller:\n  ros__parameters:\n    alpha: .nan\n',
            r"'alpha' = nan is not a finite number in \[0, 1e\+06\]",
        ),
        ('outer_force_controller:\n  ros__parameters:\n    gamma:\n', "'gamma' has no value; expected a finite number"),
        (
            'outer_force_controller:\n  ros__parameters:\n    controller: pid\n',
            "'controller' = 'pid' is not one of 'spr', 'ttc', 'ttca'",
        ),
        ('outer_force_controller:\n  ros__parameters:\n    k_f: fast\n', "'k_f' = 'fast' is not a finite number"),
        (
            'outer_force_controller:\n  ros__parameters:\n    gamma_min: 0.5\n    gamma_max: 0.1\n',
            'gamma_max = 0.1 must be finite and >= gamma_min = 0.5',
        ),
        (
            'outer_force_controller:\n  ros__parameters:\n    sensor_timeout_ms: 20.0\n    stale_resume_ms: 20.0\n',
            r'stale_resume_ms = 20.0 is not above sensor_timeout_ms = 20.0, so no stale stop could ride through; '
            r'accepted: 0 \(off\) or stale_resume_ms > sensor_timeout_ms',
        ),
        ('outer_force_controller:\n  k_f: 0.5\n', 'must hold exactly one key, ros__parameters'),
        ('- 1\n- 2\n', 'expected a mapping of node names'),
        ('outer_force_controller: {ros__parameters: [1, 2}\n', 'not valid YAML'),
    ],
)
def test_bad_controller_params_files_name_the_key_and_the_accepted_range(
    tmp_path: Path, body: str, expected: str
) -> None:
    with pytest.raises(ParamsError, match=expected):
        load_controller([write(tmp_path, body)])


def test_an_integer_for_a_double_loads_as_that_number_as_the_node_takes_it(tmp_path: Path) -> None:
    """``k_f: 1`` starts the node (force_control.ros.parameters.declare); offline it loads alike."""
    config = load_controller([write(tmp_path, 'outer_force_controller:\n  ros__parameters:\n    k_f: 1\n')])
    assert config.law.k_f == 1.0 and isinstance(config.law.k_f, float)
    spec = next(s for s in CONTROLLER_PARAMS if s.name == 'k_f')
    with pytest.raises(ParamsError, match='no double holds exactly'):
        spec.check(2**53 + 1)


def test_missing_file_is_reported_with_its_path(tmp_path: Path) -> None:
    with pytest.raises(ParamsError, match='cannot read params file'):
        read_params_file(tmp_path / 'nope.yaml', 'outer_force_controller')


def test_every_parameter_default_passes_its_own_check() -> None:
    for spec in CONTROLLER_PARAMS:
        assert spec.check(spec.default) == spec.default
        assert spec.doc


def test_markdown_table_lists_every_parameter_with_its_range() -> None:
    table = markdown_table(CONTROLLER_PARAMS)
    assert all(f'`{spec.name}`' in table for spec in CONTROLLER_PARAMS)
    assert '[1e-09, 100]' in table


FLOAT_ROW = next(s for s in CONTROLLER_PARAMS if s.name == 'alpha')
LIST_ROW = next(s for s in CONTROLLER_PARAMS if s.name == 'force_axis')


def cli_typed(name: str, value: object) -> object:
    """The Parameter `ros2 param load` of a `ros2 param dump` sends: the value's str(), read as YAML."""
    from rcl_interfaces.msg import Parameter as ParameterMsg
    from rclpy.parameter import Parameter, get_parameter_value

    return Parameter.from_parameter_msg(ParameterMsg(name=name, value=get_parameter_value(str(value))))


@given(st.floats(allow_nan=False, allow_infinity=False))
def test_every_dumped_float_loads_back_as_that_float(value: float) -> None:
    from rclpy.parameter import Parameter

    from force_control.ros.parameters import as_declared

    loaded = as_declared(FLOAT_ROW, cli_typed(FLOAT_ROW.name, value))  # type: ignore[arg-type]
    assert loaded.type_ is Parameter.Type.DOUBLE and loaded.value == value


@given(st.lists(st.floats(allow_nan=False, allow_infinity=False) | st.integers(-(10**6), 10**6), max_size=6))
def test_every_dumped_list_of_numbers_loads_back_as_a_double_array(values: list[float]) -> None:
    from rclpy.parameter import Parameter

    from force_control.ros.parameters import as_declared

    loaded = as_declared(LIST_ROW, cli_typed(LIST_ROW.name, values))  # type: ignore[arg-type]
    assert loaded.type_ is Parameter.Type.DOUBLE_ARRAY and list(loaded.value) == [float(v) for v in values]


def test_values_that_are_no_number_are_left_for_rclpy_to_refuse() -> None:

    from force_control.ros.parameters import as_declared

    for text in ('seven', 'true', '[1.0, x]'):
        parameter = cli_typed(FLOAT_ROW.name, text)
        assert as_declared(FLOAT_ROW, parameter) is parameter  # type: ignore[arg-type]
    parameter = cli_typed(LIST_ROW.name, '[1.0, x]')
    assert as_declared(LIST_ROW, parameter) is parameter  # type: ignore[arg-type]


def test_a_pi_check_without_the_servos_figures_is_refused_naming_them() -> None:
    needs = r"servo.inner_loop = 'pi' .* needs servo.mass_kg and servo.k_v_ns_per_m and gamma \(0: not given\)"
    with pytest.raises(ParamsError, match=needs):
        load_controller(overrides={'servo.inner_loop': 'pi'})
    given = {
        'servo.inner_loop': 'pi',
        'servo.mass_kg': 412.0,
        'servo.k_v_ns_per_m': 30000.0,
        'servo.k_i_n_per_m': 4e6,
        'gamma': 1 / 86.9,
    }
    with pytest.raises(ParamsError, match=r'needs gamma \(0: not given\)'):
        load_controller(overrides={**given, 'gamma': 0.0})
    with pytest.raises(ParamsError, match='the stability limit of the PI servo'):
        load_controller(overrides={**given, 'k_f': 2.0})
    assert load_controller(overrides={**given, 'k_f': 1.8}).law.k_f == 1.8


def test_every_field_of_the_configuration_is_filled_by_exactly_one_row() -> None:
    """The table is the one source: a field no row fills, a field two rows fill and a path no
    field has are each refused when the table builds (found by this test, not by a user)."""
    without_k_f = tuple(spec for spec in CONTROLLER_PARAMS if spec.name != 'k_f')
    with pytest.raises(TypeError, match=r"no row fills LawParams\.k_f \('law\.k_f'\)"):
        construct(ControllerConfig, without_k_f, DEFAULT_VALUES)
    twice = (*CONTROLLER_PARAMS, replace(ROWS['alpha'], name='alpha_again'))
    with pytest.raises(TypeError, match=r"two rows fill 'law\.alpha' \(the second: 'alpha_again'\)"):
        construct(ControllerConfig, twice, {**DEFAULT_VALUES, 'alpha_again': 1.0})
    astray = (*CONTROLLER_PARAMS, replace(ROWS['alpha'], name='beta', fills=('law.beta',)))
    with pytest.raises(TypeError, match=r"ControllerConfig has no field 'law\.beta'"):
        construct(ControllerConfig, astray, {**DEFAULT_VALUES, 'beta': 1.0})
    # Each filled field holds its row's default through the row's converter.
    config = CONTROLLER.defaults()
    for spec in CONTROLLER_PARAMS:
        for fill in spec.targets():
            value: object = config
            for part in fill.path.split('.'):
                value = getattr(value, part)
            uses = [DEFAULT_VALUES[name] for name in fill.uses]
            assert value == (spec.default if fill.convert is None else fill.convert(spec.default, *uses)), fill.path


def test_the_rows_written_as_generate_parameter_librarys_yaml_keep_every_row() -> None:
    tree = yaml.safe_load(gpl_yaml(CONTROLLER))
    assert list(tree) == ['outer_force_controller']
    types = {bool: 'bool', int: 'int', float: 'double', str: 'string', list: 'double_array'}
    for spec in CONTROLLER_PARAMS:
        entry = tree['outer_force_controller']
        for part in spec.name.split('.'):
            entry = entry[part]
        assert entry['type'] == types[spec.kind] and entry['default_value'] == spec.default, spec.name
        assert entry['read_only'] == spec.read_only and entry['description'].startswith(spec.doc)
        validation = entry.get('validation', {})
        if spec.choices:
            assert validation == {'one_of<>': [list(spec.choices)]}
        elif spec.minimum is not None and spec.maximum is not None:
            assert validation == {'bounds<>': [spec.minimum, spec.maximum]}


def test_following_targets_on_the_twist_interface_is_checked_naming_the_accepted() -> None:
    """twist.follow_targets: the twist interface only, a sensor frame to carry the axis with,
    and the twist in the base frame or the sensor's (the frames the kinematics can say it in)."""
    arm = {'command_interface': 'twist', 'twist.follow_targets': True, 'sensor_frame_id': 'tool0'}
    for frame in ('base_link', 'tool0'):
        config = load_controller(overrides={**arm, 'twist.frame_id': frame})
        assert config.command.kinematic and config.command.twist_frame_id == frame
    with pytest.raises(ParamsError) as refused:
        load_controller(overrides={**arm, 'twist.frame_id': 'ft_sensor'})
    assert "not twist.frame_id = 'ft_sensor'; accepted: 'base_link' or 'tool0'" in str(refused.value)
    with pytest.raises(ParamsError) as refused:
        load_controller(overrides={'command_interface': 'joint_velocities', 'twist.follow_targets': True,
                                   'sensor_frame_id': 'tool0'})  # fmt: skip
    assert "twist.follow_targets = true is for the twist interface, not command_interface = 'joint_velocities'" in str(
        refused.value
    )
    assert not load_controller(overrides={'command_interface': 'twist'}).command.kinematic  # the 1-D twist
