"""A parameter added as one row reaches the node, the offline simulator, the docs and the bad-input
tests with no other edit (force_control.paramspec.Table).

The scratch parameter is a field of a law extended the way a user extends it (a subclass of
LawParams with one more field, the configuration that holds it) and one row filling it, beside
the controller's own rows and checks; nothing of the product is edited for it.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest
from rclpy.parameter import Parameter
from test_bad_parameters import bad_values

from force_control.config import CONTROLLER, DEFAULTS
from force_control.core.controller import ControllerConfig
from force_control.core.laws import LawParams
from force_control.core.vector import slots
from force_control.errors import ParamsError
from force_control.nodes.controller_node import OuterForceController
from force_control.params import CONTROLLER_PARAMS, NODE_NAME
from force_control.paramspec import ParamSpec, Table, gpl_yaml, markdown_table
from rosgraph import Graph, graph, write_params
from sim_stage.offline import simulate
from sim_stage.stage_config import load_stage

CONFIG = Path(__file__).resolve().parents[1] / 'config'


@dataclass(frozen=True)
class ScratchLaw(LawParams):
    scratch_gain_per_s: float


@dataclass(frozen=True)
class ScratchConfig(ControllerConfig):
    law: ScratchLaw


ROW = ParamSpec(
    'scratch_gain_per_s',
    float,
    0.25,
    'a scratch gain, added as one row',
    '1/s',
    0.0,
    2.0,
    fills=('law.scratch_gain_per_s',),
)
TABLE: Table[ScratchConfig] = Table(NODE_NAME, (*CONTROLLER_PARAMS, ROW), ScratchConfig, CONTROLLER.checks)


def test_the_row_builds_into_the_configuration_with_its_default_and_a_given_value(tmp_path: Path) -> None:
    assert TABLE.defaults().law.scratch_gain_per_s == 0.25
    path = write_params(tmp_path / 'scratch.yaml', {NODE_NAME: {'scratch_gain_per_s': 1.5, 'k_f': 0.4}})
    config = TABLE.load([path])
    assert (config.law.scratch_gain_per_s, config.law.k_f) == (1.5, 0.4)
    # Every other field is what the product's own table builds, which knows no such parameter.
    assert config.law == ScratchLaw(**{**vars(CONTROLLER.build({'k_f': 0.4}).law), 'scratch_gain_per_s': 1.5})
    with pytest.raises(ParamsError, match="unknown parameter 'scratch_gain_per_s'"):
        CONTROLLER.load([path])


def test_the_row_is_in_the_documents_tables() -> None:
    line = next(line for line in markdown_table(TABLE.rows).splitlines() if '`scratch_gain_per_s`' in line)
    assert '`0.25`' in line and 'a finite number in [0, 2]' in line and 'a scratch gain, added as one row' in line
    assert 'scratch_gain_per_s:\n    type: double\n    default_value: 0.25' in gpl_yaml(TABLE)


def test_the_offline_simulator_takes_the_extended_law_and_hands_the_kernels_its_slot() -> None:
    stage = load_stage([CONFIG / 'jhu_stage.yaml', CONFIG / 'sine_test.yaml'])
    config = TABLE.load([CONFIG / 'jhu_stage.yaml', CONFIG / 'sine_test.yaml'], {'scratch_gain_per_s': 0.75})
    vector = config.law.to_array()
    assert vector[slots(ScratchLaw)['scratch_gain_per_s']] == 0.75
    assert len(vector) == len(DEFAULTS.law.to_array()) + 1
    base = CONTROLLER.load([CONFIG / 'jhu_stage.yaml', CONFIG / 'sine_test.yaml'])
    extended, plain = (simulate([stage.scenario(c, 1.0)]) for c in (config, base))
    # The kernels do not use the scratch slot: the same run, bit for bit.
    assert np.array_equal(extended.force_n, plain.force_n)


@pytest.mark.parametrize(('what', 'value'), bad_values(ROW), ids=[what for what, _ in bad_values(ROW)])
def test_every_bad_value_of_the_row_is_refused_offline_naming_it(what: str, value: object) -> None:
    with pytest.raises(ParamsError) as refused:
        TABLE.build({'scratch_gain_per_s': value})
    assert f"'scratch_gain_per_s' = {value!r}" in str(refused.value)
    assert ROW.accepted() in str(refused.value)


@pytest.fixture(scope='module')
def node() -> Iterator[tuple[Graph, OuterForceController]]:
    with graph() as g:
        controller = g.add(OuterForceController(TABLE, context=g.context))
        yield g, controller


def test_the_node_declares_the_row_with_its_range_and_description(node: tuple[Graph, OuterForceController]) -> None:
    g, _ = node
    assert 'scratch_gain_per_s' in g.list_parameters(NODE_NAME)
    descriptor = g.describe(NODE_NAME, ['scratch_gain_per_s'])[0]
    assert 'a scratch gain, added as one row [1/s]' in descriptor.description
    assert (descriptor.floating_point_range[0].from_value, descriptor.floating_point_range[0].to_value) == (0.0, 2.0)


def test_the_node_takes_a_good_value_live_into_its_configuration(node: tuple[Graph, OuterForceController]) -> None:
    g, controller = node
    assert controller.config.law.scratch_gain_per_s == 0.25
    result = g.set_parameters(NODE_NAME, {'scratch_gain_per_s': 1.25})[0]
    assert result.successful, result.reason
    assert g.spin_until(lambda: controller.config.law.scratch_gain_per_s == 1.25, 10.0)


@pytest.mark.parametrize(('what', 'value'), bad_values(ROW), ids=[what for what, _ in bad_values(ROW)])
def test_the_node_refuses_every_bad_value_of_the_row_and_changes_nothing(
    node: tuple[Graph, OuterForceController], what: str, value: object
) -> None:
    g, controller = node
    before = g.get_parameters(NODE_NAME, ['scratch_gain_per_s'])
    result = g.set_parameters(NODE_NAME, {'scratch_gain_per_s': value})[0]
    assert not result.successful, f'took scratch_gain_per_s = {value!r} ({what})'
    assert result.reason.strip() and '\n' not in result.reason.strip()
    assert g.get_parameters(NODE_NAME, ['scratch_gain_per_s']) == before
    assert math.isfinite(controller.config.law.scratch_gain_per_s)


def test_a_params_file_value_reaches_the_node_at_start(tmp_path: Path) -> None:
    with graph() as g:
        controller = g.add(
            OuterForceController(
                TABLE, context=g.context, parameter_overrides=[Parameter('scratch_gain_per_s', value=0.5)]
            )
        )
        assert controller.config.law.scratch_gain_per_s == 0.5
