"""Contact transitions and the controller's safety latch, through the real nodes in one process."""

from __future__ import annotations

import math
from collections.abc import Iterator

import numpy as np
import pytest
from geometry_msgs.msg import WrenchStamped
from rclpy.parameter import Parameter
from std_msgs.msg import Float64MultiArray

from conftest import CONFIG
from force_control.core.laws import FLAG_CONTACT
from force_control.core.safety import StopReason
from force_control.nodes.controller_node import OuterForceController
from force_control.params import CONTROLLER_PARAMS
from force_control.paramspec import load
from force_control.protocol import STATE_FIELDS, parse_sample_echo, sample_echo
from force_control.ros.stamps import to_time
from rosgraph import Graph, graph
from sim_stage.params import STAGE_PARAMS
from sim_stage.stage_node import StageNode

FILES = [CONFIG / 'jhu_stage.yaml', CONFIG / 'sine_test.yaml']
FIELD = {name: i for i, name in enumerate(STATE_FIELDS)}
WRENCH = 'force_torque_sensor_broadcaster/wrench'


def params(table: object, node: str, values: dict[str, object]) -> list[Parameter]:
    merged = {**load(table, node, FILES), **values}  # type: ignore[arg-type]
    return [Parameter(k, value=v) for k, v in merged.items() if not (isinstance(v, list) and not v)]


@pytest.mark.parametrize('controller', ['spr', 'ttc', 'ttca'])
def test_contact_from_1_mm_off_without_overshoot_and_feedforward_only_in_contact(controller: str) -> None:
    """Bound: the force overshoots f_d by less than 0.05 N on contact.

    The model approaches at k_f f_d = 0.15 m/s and its servo lags 14 ms (m/k_v), which gives
    about 0.03 N; 0.05 N leaves room for the law's differences, not for a bounce.
    """
    with graph() as g:
        states = g.collect_states('outer_force_controller/state')
        g.add(
            OuterForceController(
                context=g.context,
                parameter_overrides=params(
                    CONTROLLER_PARAMS, 'outer_force_controller', {'controller': controller, 'use_sim_time': True}
                ),
            )
        )
        g.spin_for(0.2)
        g.add(
            StageNode(
                context=g.context,
                parameter_overrides=params(
                    STAGE_PARAMS,
                    'sim_stage',
                    {'mode': 'lockstep', 'initial_gap_m': 0.001, 'initial_force_n': 0.0, 'wait_for_controller_s': 30.0},
                ),
            )
        )
        assert g.spin_until(lambda: len(states) >= 1500, 120.0)
    data = np.array([s for s in states[:1500]])
    force, desired = data[:, FIELD['f_n']], data[:, FIELD['f_d_n']]
    contact = (data[:, FIELD['flags']].astype(int) & FLAG_CONTACT) > 0
    feedforward = data[:, FIELD['xd_dot_m_per_s']] + 0.5 * data[:, FIELD['df_n']]
    assert force[0] < 0.001 and not contact[0], 'the stage must start off the surface'
    touch = int(np.argmax(contact))
    assert 0 < touch < 100, 'contact within 0.1 s'
    assert np.max(force - desired) < 0.05
    assert np.all(np.abs(feedforward[~contact]) < 1e-12), 'feed-forward out of contact'
    if controller == 'spr':
        assert np.all(np.abs(feedforward) < 1e-12)
    else:
        assert np.abs(feedforward[contact][100:]).max() > 1e-3, 'TTC/TTCA feed forward in contact'


class FakeSensor:
    """The test plays the force sensor: one wrench per call, stamps 1 ms apart."""

    def __init__(self, g: Graph) -> None:
        self.g = g
        self.publisher = g.probe.create_publisher(WrenchStamped, WRENCH, 10)
        self.commands = g.collect(Float64MultiArray, 'velocity_controller/commands')
        self.states = g.collect_states('outer_force_controller/state')
        self.stamp_ns = 1_000_000_000

    def send(self, force_n: float) -> tuple[float, float]:
        """Publish one reading; return (the command answering it, the state's stop code)."""
        self.stamp_ns += 1_000_000
        msg = WrenchStamped()
        msg.header.stamp = to_time(self.stamp_ns)
        msg.header.frame_id = 'ft_sensor'  # the controller's sensor_frame_id
        msg.wrench.force.z = force_n
        stamp = self.stamp_ns
        self.publisher.publish(msg)

        def answered() -> bool:
            return any(
                parse_sample_echo(c.layout.dim[0].label) == stamp for c in self.commands if c.layout.dim
            ) and any(abs(s[0] - stamp / 1e9) < 1e-12 for s in self.states)

        assert self.g.spin_until(answered, 10.0), f'no answer to the sample at {stamp}'
        command = next(c.data[0] for c in self.commands if c.layout.dim and c.layout.dim[0].label == sample_echo(stamp))
        state = next(s for s in self.states if abs(s[0] - stamp / 1e9) < 1e-12)
        return command, state[FIELD['stop']]


@pytest.fixture
def sensor() -> Iterator[FakeSensor]:
    with graph() as g:
        g.add(
            OuterForceController(
                context=g.context,
                parameter_overrides=params(
                    CONTROLLER_PARAMS,
                    'outer_force_controller',
                    {'controller': 'spr', 'sensor_timeout_ms': 200.0, 'reference.type': 'constant'},
                ),
            )
        )
        fake = FakeSensor(g)
        assert g.spin_until(lambda: fake.publisher.get_subscription_count() > 0, 10.0)
        yield fake


@pytest.mark.parametrize(
    ('reading', 'reason'),
    [
        (math.nan, StopReason.NON_FINITE),
        (math.inf, StopReason.NON_FINITE),
        (2.0, StopReason.OVER_RANGE),
        (-2.5, StopReason.OVER_RANGE),
        (1.6, StopReason.OVER_FORCE),
    ],
)
def test_a_bad_reading_latches_the_safe_stop_on_that_sample_and_reset_clears_it(
    sensor: FakeSensor, reading: float, reason: int
) -> None:
    for _ in range(5):
        command, stop = sensor.send(0.25)
        assert stop == 0 and command == pytest.approx(0.5 * 0.05)
    command, stop = sensor.send(reading)
    assert (command, stop) == (0.0, reason)
    command, stop = sensor.send(0.25)
    assert (command, stop) == (0.0, reason), 'the stop is latched'
    response = sensor.g.trigger('/outer_force_controller/reset')
    assert response.success, response.message
    command, stop = sensor.send(0.25)
    assert stop == 0 and command > 0.0


def test_a_stale_sensor_latches_the_stop_and_reset_waits_for_fresh_samples(sensor: FakeSensor) -> None:
    sensor.send(0.25)
    stopped = sensor.g.spin_until(
        lambda: any(s[FIELD['stop']] == StopReason.STALE for s in sensor.states), 0.01
    ) or sensor.g.spin_until(
        lambda: any(c.layout.dim and c.layout.dim[0].label == 'safe_stop' for c in sensor.commands), 5.0
    )
    assert stopped, 'no stale-sensor stop'
    refused = sensor.g.trigger('/outer_force_controller/reset')
    assert not refused.success and 'stale' in refused.message
    command, stop = sensor.send(0.25)
    assert (command, stop) == (0.0, StopReason.STALE)
    response = sensor.g.trigger('/outer_force_controller/reset')
    assert response.success, response.message
    command, stop = sensor.send(0.25)
    assert stop == 0 and command > 0.0


def test_tare_removes_the_bias_out_of_contact_and_is_refused_in_contact(sensor: FakeSensor) -> None:
    for _ in range(100):
        sensor.send(0.01)  # below the contact threshold: a bias, not a contact
    response = sensor.g.trigger('/outer_force_controller/tare')
    assert response.success, response.message
    assert 'bias 0.01 N' in response.message
    command, _ = sensor.send(0.01)
    assert command == pytest.approx(0.5 * 0.3)  # the law now sees 0 N
    for _ in range(3):
        sensor.send(0.3)
    refused = sensor.g.trigger('/outer_force_controller/tare')
    assert not refused.success and 'in contact' in refused.message
