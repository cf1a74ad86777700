"""A lockstep stage released from ``paused``, and the controller's first answer under sim time,
wait for their writers' matches: no sample is lost.

The late reader lives in a context (a DDS participant) of its own, as a recorder does in its
own process, and is created just before the release (or the first sample): the graph shows it
and its side of each match is in, but the writer's side may not be yet. Nobody sleeps
MATCH_SETTLE_S here.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from typing import Any

from geometry_msgs.msg import WrenchStamped
from rcl_interfaces.msg import Log
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from test_bad_messages import wrench

from conftest import CONFIG
from force_control.nodes.controller_node import OuterForceController
from force_control.params import CONTROLLER_PARAMS
from force_control.paramspec import load
from force_control_msgs.msg import ControllerState
from rosgraph import RELIABLE, Graph, graph, private_context
from sim_stage.params import STAGE_PARAMS
from sim_stage.stage_node import StageNode

FILES = [CONFIG / 'jhu_stage.yaml', CONFIG / 'sine_test.yaml']
TOPICS = {'/force_torque_sensor_broadcaster/wrench': WrenchStamped, '/joint_states': JointState, '/clock': Clock}
DT_NS = 1_000_000


def params(table: object, node: str, values: dict[str, object]) -> list[Parameter]:
    merged = {**load(table, node, FILES), **values}  # type: ignore[arg-type]
    return [Parameter(k, value=v) for k, v in merged.items() if not (isinstance(v, list) and not v)]


def stamp_ns(msg: Any) -> int:
    time_msg = msg.clock if isinstance(msg, Clock) else msg.header.stamp
    return int(time_msg.sec) * 10**9 + int(time_msg.nanosec)


@dataclass
class LateReader:
    """A node of another context, spun by its own executor, that collects what it reads."""

    node: Node
    executor: SingleThreadedExecutor
    received: dict[str, list[Any]] = field(default_factory=dict)

    def subscribe(self, topic: str, msg_type: Any, qos: QoSProfile = RELIABLE) -> Any:
        messages = self.received.setdefault(topic, [])
        return self.node.create_subscription(msg_type, topic, messages.append, qos)

    def spin(self) -> None:
        for _ in range(100):  # one callback per spin_once: take what is waiting
            self.executor.spin_once(timeout_sec=0.0)


@contextmanager
def late_reader() -> Iterator[LateReader]:
    with private_context() as context:
        node = Node('late_reader', context=context)
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(node)
        try:
            yield LateReader(node, executor)
        finally:
            executor.remove_node(node)
            node.destroy_node()
            executor.shutdown()


def spin_both(g: Graph, reader: LateReader, predicate: Callable[[], bool], timeout_s: float) -> bool:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        g.spin_for(0.01)
        reader.spin()
        if predicate():
            return True
    return predicate()


def subscribe_just_before_release(g: Graph, reader: LateReader, qos: dict[str, QoSProfile] | None = None) -> None:
    """Subscribe to every data topic and wait until the stage's graph shows each subscription
    and each has matched the stage on its own side - what a recorder's status reports."""
    subscriptions = [reader.subscribe(t, m, (qos or {}).get(t, RELIABLE)) for t, m in TOPICS.items()]

    def seen_and_matched() -> bool:
        seen = all(
            any(i.node_name == 'late_reader' for i in g.probe.get_subscriptions_info_by_topic(t)) for t in TOPICS
        )
        compatible = [s for s in subscriptions if s.topic_name not in (qos or {})]
        return seen and all(s.get_publisher_count() > 0 for s in compatible)

    assert spin_both(g, reader, seen_and_matched, 30.0), 'the late reader never appeared in the graph'


def release(g: Graph) -> None:
    assert all(r.successful for r in g.set_parameters('sim_stage', {'paused': False}))


def test_the_first_sample_after_a_mid_run_release_reaches_a_reader_subscribed_just_before() -> None:
    stage_values = {'mode': 'lockstep', 'initial_force_n': 0.3, 'wait_for_controller_s': 30.0}
    controller_values = {'controller': 'ttca', 'reference.frequency_hz': 1.0, 'use_sim_time': True}
    with graph() as g, late_reader() as reader:
        joints = g.collect(JointState, 'joint_states')
        g.add(
            OuterForceController(
                context=g.context,
                parameter_overrides=params(CONTROLLER_PARAMS, 'outer_force_controller', controller_values),
            )
        )
        g.spin_for(0.2)
        g.add(StageNode(context=g.context, parameter_overrides=params(STAGE_PARAMS, 'sim_stage', stage_values)))
        assert g.spin_until(lambda: len(joints) >= 200, 60.0), f'{len(joints)} samples'
        assert all(r.successful for r in g.set_parameters('sim_stage', {'paused': True}))
        g.spin_for(0.3)
        held = len(joints)
        subscribe_just_before_release(g, reader)
        assert len(joints) == held, 'a paused stage publishes nothing'
        release(g)
        assert spin_both(g, reader, lambda: all(reader.received[t] for t in TOPICS), 30.0), 'nothing arrived'
        assert g.spin_until(lambda: len(joints) > held + 100, 30.0), 'the run did not go on after the release'
    for topic in TOPICS:
        assert stamp_ns(reader.received[topic][0]) == held * DT_NS, f'{topic}: the first sample after the release'
    assert [stamp_ns(j) for j in joints] == [n * DT_NS for n in range(len(joints))], 'no sample lost or repeated'


def test_a_stage_started_paused_without_a_controller_free_runs_from_sample_0_for_a_late_reader() -> None:
    stage_values = {'mode': 'lockstep', 'paused': True, 'wait_for_controller_s': 0.0}
    with graph() as g, late_reader() as reader:
        g.add(StageNode(context=g.context, parameter_overrides=params(STAGE_PARAMS, 'sim_stage', stage_values)))
        subscribe_just_before_release(g, reader)
        assert all(not reader.received[t] for t in TOPICS), 'a paused stage publishes nothing'
        release(g)
        assert spin_both(g, reader, lambda: all(len(reader.received[t]) >= 10 for t in TOPICS), 30.0)
    for topic in TOPICS:
        stamps = [stamp_ns(m) for m in reader.received[topic]]
        assert stamps == [n * DT_NS for n in range(len(stamps))], f'{topic}: free-running from sample 0'


def test_a_reader_that_can_never_match_delays_the_release_only_until_the_wait_gives_up() -> None:
    """A transient-local /clock reader is incompatible with the stage's volatile writer: the graph
    shows it but it never matches. The stage warns, naming the topic, and runs on."""
    stage_values = {'mode': 'lockstep', 'paused': True, 'wait_for_controller_s': 0.0}
    never = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
    with graph() as g, late_reader() as reader:
        logs = g.collect(Log, '/rosout', QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE))
        g.add(StageNode(context=g.context, parameter_overrides=params(STAGE_PARAMS, 'sim_stage', stage_values)))
        subscribe_just_before_release(g, reader, qos={'/clock': never})
        release(g)
        wrenches = reader.received['/force_torque_sensor_broadcaster/wrench']
        assert spin_both(g, reader, lambda: len(wrenches) >= 10, 30.0), 'the stage never ran on'

        def warned() -> bool:
            return any(
                log.name == 'sim_stage' and 'released from pause' in log.msg and '/clock' in log.msg for log in logs
            )

        assert g.spin_until(warned, 10.0), [log.msg for log in logs]
    assert reader.received['/clock'] == []
    assert [stamp_ns(w) for w in wrenches] == [n * DT_NS for n in range(len(wrenches))]


CONTROLLER_OUTPUTS = {
    '/outer_force_controller/state': ControllerState,
    '/velocity_controller/commands': Float64MultiArray,
}


def first_answer(reader_qos: QoSProfile) -> tuple[LateReader, list[Log], list[Float64MultiArray]]:
    """An in-process controller on sim time, a late reader of its outputs subscribed (``reader_qos``)
    just before its first sample, and that sample: (the reader, /rosout, the probe's commands)."""
    values = {'controller': 'ttca', 'use_sim_time': True}
    with graph() as g, late_reader() as reader:
        logs = g.collect(Log, '/rosout', QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE))
        commands = g.collect(Float64MultiArray, 'velocity_controller/commands')
        g.add(
            OuterForceController(
                context=g.context, parameter_overrides=params(CONTROLLER_PARAMS, 'outer_force_controller', values)
            )
        )
        clock = g.probe.create_publisher(Clock, '/clock', RELIABLE)
        sensor = g.probe.create_publisher(WrenchStamped, 'force_torque_sensor_broadcaster/wrench', RELIABLE)
        assert g.spin_until(lambda: sensor.get_subscription_count() > 0 and g.collectors_matched(), 30.0)
        subscriptions = [reader.subscribe(t, m, reader_qos) for t, m in CONTROLLER_OUTPUTS.items()]

        def seen_and_matched() -> bool:
            info = g.probe.get_subscriptions_info_by_topic
            seen = all(any(i.node_name == 'late_reader' for i in info(t)) for t in CONTROLLER_OUTPUTS)
            compatible = reader_qos.durability != DurabilityPolicy.TRANSIENT_LOCAL
            return seen and (not compatible or all(s.get_publisher_count() > 0 for s in subscriptions))

        assert spin_both(g, reader, seen_and_matched, 30.0), 'the late reader never appeared in the graph'
        clock.publish(Clock())
        sensor.publish(wrench(0, 0.3))
        assert spin_both(g, reader, lambda: len(commands) >= 1, 30.0), 'the first sample was never answered'
        spin_both(g, reader, lambda: all(reader.received[t] for t in CONTROLLER_OUTPUTS), 5.0)
        return reader, list(logs), list(commands)


def test_the_controllers_first_answer_under_sim_time_reaches_a_reader_subscribed_just_before() -> None:
    reader, logs, commands = first_answer(RELIABLE)
    for topic in CONTROLLER_OUTPUTS:
        assert len(reader.received[topic]) == 1, f'{topic}: the answer to sample 0'
    assert reader.received['/outer_force_controller/state'][0].header.stamp.nanosec == 0
    assert reader.received['/velocity_controller/commands'][0].layout.dim[0].label == commands[0].layout.dim[0].label
    assert not [log.msg for log in logs if 'had not matched' in log.msg]


def test_a_reader_of_the_controller_that_can_never_match_delays_its_first_answer_only_until_the_wait_gives_up() -> None:
    never = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
    reader, logs, commands = first_answer(never)
    assert len(commands) == 1, 'answered anyway'
    warnings = [log.msg for log in logs if log.name == 'outer_force_controller' and 'had not matched' in log.msg]
    assert len(warnings) == 1 and all(t in warnings[0] for t in CONTROLLER_OUTPUTS), [log.msg for log in logs]
    assert all(not reader.received[t] for t in CONTROLLER_OUTPUTS)
