"""The models the stage's unit tests run on, built from sim_stage's table (its rows hold every
default; the dataclasses have none): the node's sensor, and the ideal axis - the table's plant
without friction, a motor limit or a command clip, a velocity servo without a position loop
(what the paper's theorems assume). ``ideal_plant(...)``, ``node_sensor(...)`` and
``scenario_of(...)`` change what a test names."""

from __future__ import annotations

import math
from dataclasses import replace
from typing import Any

from sim_stage.models.plant_params import PlantParams
from sim_stage.models.sensor import SensorParams
from sim_stage.scenario import Scenario
from sim_stage.stage_config import STAGE

NODE = STAGE.build({})
SENSOR = NODE.sensor
IDEAL = replace(
    NODE.plant,
    force_limit_n=math.inf,
    no_load_speed_m_per_s=math.inf,
    command_limit_m_per_s=math.inf,
    coulomb_n=0.0,
    stiction_n=0.0,
    viscous_ns_per_m=0.0,
    k_p_per_s=0.0,
)


def ideal_plant(**changes: Any) -> PlantParams:
    """The ideal axis with ``changes``."""
    return replace(IDEAL, **changes)


def node_sensor(**changes: Any) -> SensorParams:
    """The node's sensor with ``changes``."""
    return replace(SENSOR, **changes)


def scenario_of(**fields: Any) -> Scenario:
    """A scenario on the ideal axis and the node's sensor unless ``fields`` name others."""
    return Scenario(**{'plant': IDEAL, 'sensor': SENSOR, **fields})
