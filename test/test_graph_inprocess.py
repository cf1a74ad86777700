"""The nodes in one process (private context, one executor): lockstep against the offline loop."""

from __future__ import annotations

import numpy as np
from geometry_msgs.msg import WrenchStamped
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from conftest import CONFIG
from force_control.controller_node import OuterForceController
from force_control.offline import Scenario, simulate
from force_control.params import CONTROLLER_PARAMS, load_controller
from rosgraph import graph
from sim_stage.params import STAGE_PARAMS, load_stage
from sim_stage.paramspec import load
from sim_stage.protocol import STATE_FIELDS
from sim_stage.stage_node import StageNode

FILES = [CONFIG / 'jhu_stage.yaml', CONFIG / 'sine_test.yaml']
FIELD = {name: i for i, name in enumerate(STATE_FIELDS)}


def overrides(table: object, node: str, values: dict[str, object]) -> list[Parameter]:
    """The node's parameters as the params files set them, plus ``values``."""
    merged = {**load(table, node, FILES), **values}  # type: ignore[arg-type]
    return [Parameter(k, value=v) for k, v in merged.items() if not (isinstance(v, list) and not v)]


def test_lockstep_in_one_process_reproduces_the_offline_loop() -> None:
    steps = 1500
    stage_values = {'mode': 'lockstep', 'initial_force_n': 0.3, 'wait_for_controller_s': 30.0}
    controller_values = {'controller': 'ttca', 'reference.frequency_hz': 1.0, 'use_sim_time': True}
    with graph() as g:
        wrenches = g.collect(WrenchStamped, 'force_torque_sensor_broadcaster/wrench')
        joints = g.collect(JointState, 'joint_states')
        states = g.collect(Float64MultiArray, 'outer_force_controller/state')
        g.add(OuterForceController(context=g.context, parameter_overrides=overrides(
            CONTROLLER_PARAMS, 'outer_force_controller', controller_values)))
        g.spin_for(0.2)
        g.add(StageNode(context=g.context, parameter_overrides=overrides(STAGE_PARAMS, 'sim_stage', stage_values)))
        assert g.spin_until(lambda: len(states) >= steps, 120.0), f'{len(states)} states'
    stage = load_stage(FILES, overrides={'initial_force_n': 0.3})
    law = load_controller(FILES, overrides={'controller': 'ttca', 'reference.frequency_hz': 1.0})
    offline = simulate([Scenario(law=law.law, reference=law.reference, plant=stage.plant,
                                 sensor=stage.sensor, duration_s=steps * stage.dt_s, dt_s=stage.dt_s)])
    data = np.array([s.data for s in states[:steps]])
    index = np.round(data[:, FIELD['stamp_s']] / stage.dt_s).astype(int)
    assert index.tolist() == list(range(steps))
    reading = np.array([w.wrench.force.z for w in wrenches[:steps]])
    position = np.array([j.position[0] for j in joints[:steps]])
    assert np.max(np.abs(reading - offline.measured_n[0])) <= 1e-9
    assert np.max(np.abs(data[:, FIELD['xd_dot_m_per_s']] - offline.command_m_per_s[0])) <= 1e-9
    assert np.max(np.abs(data[:, FIELD['gamma_hat_m_per_n']] - offline.gamma_hat[0])) <= 1e-9
    assert np.max(np.abs(position - offline.position_m[0])) <= 1e-12
