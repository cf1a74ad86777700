"""The ``bag_recorder`` node: records the graph's topics into a rosbag2 (Jazzy) MCAP bag.

Subscribes raw (the CDR bytes are written as they arrive, never deserialised) to every topic
of the graph by default - the wrench, joint states, commands, the controller's state,
/diagnostics, /clock and /parameter_events - or to the comma-separated ``topics``. The graph's
own topics are subscribed at start-up so that nothing published after the recorder is up is
missed; other topics are picked up when their publishers appear. Each channel carries the
publishers' offered QoS and the type hash; each node's parameters are stored in the bag
(custom_data ``parameters/<node>``), and /parameter_events records every later change.

The bag is ``output_dir/bag_name/`` (``bag_name`` defaults to ``rosbag2_<date>-<time>``).
``~/status`` (std_srvs/Trigger) answers, as a YAML mapping, the bag's path, the messages
written per topic and the publishers matched per topic: a supervisor starts a lockstep stage
paused and releases it once the recorder has matched every publisher, so the bag holds the
run from its first sample. Ctrl-C or SIGTERM finishes the bag completely; after a SIGKILL,
``force_bag reindex`` recovers every message up to the last completed chunk. A write that
fails (a full disk) ends the bag there: the error is logged and in ``~/status``, messages are
still taken so the graph is never held up, the process exits with status 1 when stopped, and
``force_bag reindex`` recovers every chunk on disk.
"""

from __future__ import annotations

import importlib
import os
import re
import signal
import sys
import threading
import time
from collections.abc import Sequence
from dataclasses import dataclass
from datetime import datetime
from pathlib import Path
from typing import Any

import rclpy
import yaml
from rcl_interfaces.srv import GetParameters, ListParameters
from rclpy.client import Client
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node, NodeNameNonExistentError
from rclpy.parameter import parameter_value_to_python
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions
from rclpy.task import Future
from std_srvs.srv import Trigger

from force_control import protocol
from force_control.bags.format import BagError, qos_profile
from force_control.bags.writer import BagWriter
from force_control.errors import ForceControlError
from force_control.params import RECORDER_NODE_NAME, RECORDER_PARAMS
from force_control.paramspec import Values
from force_control.ros.loop import SPIN_ENV, init
from force_control.ros.parameters import declare, plain
from force_control.ros.rclpy_internals import take

# Samples DDS holds for the recorder until it takes them; as deep as the graph's writer
# histories. The recorder keeps up by taking every queue dry each turn (take_all), not by
# deeper queues (much deeper reader histories made matching with some writers unreliable).
READER_DEPTH = 1000
# How long the recorder sleeps when its queues are empty (s): READER_DEPTH samples at 1 kHz
# last a second, so a few milliseconds of batching lose nothing.
BATCH_PERIOD_S = 0.005

# A node asked for its parameters that has not answered within this long (s) is let go (its
# clients destroyed) and asked again if it is still there; at most this many are asked at once.
PARAMETER_FETCH_TIMEOUT_S = 5.0
MAX_PARAMETER_FETCHES = 8

# Nodes that only watch the graph (tests, force_param, the supervisor): no parameters to record.
OBSERVERS = ('probe', 'force_param', 'force_supervisor')

# The graph's topics and their types: subscribed from the start.
GRAPH_TOPICS = {
    '/' + protocol.WRENCH_TOPIC: 'geometry_msgs/msg/WrenchStamped',
    '/' + protocol.JOINT_STATES_TOPIC: 'sensor_msgs/msg/JointState',
    '/' + protocol.COMMAND_TOPIC: 'std_msgs/msg/Float64MultiArray',
    '/outer_force_controller/state': 'std_msgs/msg/Float64MultiArray',
    protocol.DIAGNOSTICS_TOPIC: 'diagnostic_msgs/msg/DiagnosticArray',
    protocol.CLOCK_TOPIC: 'rosgraph_msgs/msg/Clock',
    '/parameter_events': 'rcl_interfaces/msg/ParameterEvent',
}


def _duration(value: Any) -> dict[str, int]:
    nanoseconds = int(value.nanoseconds)
    return {'sec': nanoseconds // 1_000_000_000, 'nsec': nanoseconds % 1_000_000_000}


def offered_qos(profile: QoSProfile) -> dict[str, Any]:
    """A discovered publisher's QoS in rosbag2's metadata form."""
    return qos_profile(
        history=profile.history.name.lower(),
        depth=int(profile.depth),
        reliability=profile.reliability.name.lower(),
        durability=profile.durability.name.lower(),
        deadline=_duration(profile.deadline),
        lifespan=_duration(profile.lifespan),
        liveliness=profile.liveliness.name.lower(),
        liveliness_lease_duration=_duration(profile.liveliness_lease_duration),
        avoid_ros_namespace_conventions=bool(profile.avoid_ros_namespace_conventions),
    )


@dataclass
class _ParameterFetch:
    """One node being asked for its parameters: the two clients, destroyed when it ends."""

    node: str
    lister: Client
    getter: Client
    deadline: float  # time.monotonic()


class BagRecorder(Node):
    """The recorder; ``close()`` finishes the bag (run_node calls it on every exit)."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(RECORDER_NODE_NAME, **kwargs)
        v = Values(declare(self, RECORDER_PARAMS))
        name = v.text('bag_name') or datetime.now().strftime('rosbag2_%Y_%m_%d-%H_%M_%S')
        self.bag_path = Path(v.text('output_dir')).expanduser() / name
        listed = [t.strip() for t in v.text('topics').split(',') if t.strip()]
        self._wanted = {t if t.startswith('/') else '/' + t for t in listed} or set(GRAPH_TOPICS)
        self._record_parameters = v.flag('record_parameters')
        self._recording: dict[str, Any] = {}
        self._takers: list[tuple[Any, Any]] = []
        self._parameter_nodes: set[str] = set()  # asked, or being asked, for their parameters
        self._fetches: dict[str, _ParameterFetch] = {}
        for topic, type_name in GRAPH_TOPICS.items():
            if topic in self._wanted:
                self._subscribe(
                    topic, type_name, QoSProfile(depth=READER_DEPTH, reliability=ReliabilityPolicy.RELIABLE)
                )
        self.create_timer(v.number('discovery_period_s'), self._discover)
        # Last, so that a configuration error above leaves no half-made bag behind.
        self._writer = BagWriter(self.bag_path, chunk_size=v.integer('chunk_size'), compression=v.text('compression'))
        self.create_service(Trigger, '~/status', self._on_status)
        self.get_logger().info(f'recording {len(self._wanted)} topics into {self.bag_path}')

    # -- topics -------------------------------------------------------------------------------

    def _subscribe(self, topic: str, type_name: str, qos: QoSProfile) -> None:
        message_type = _import_type(type_name)

        def on_message(data: bytes, info: dict[str, int], topic: str = topic, type_name: str = type_name) -> None:
            if self._writer.failure is not None:
                return  # the bag has ended (disk full): messages are still taken, so DDS never backs up
            try:
                if topic not in self._writer.topics:
                    publishers = self.get_publishers_info_by_topic(topic)
                    hashes = {h for h in (str(i.topic_type_hash) for i in publishers) if h.startswith('RIHS01_')}
                    self._writer.add_topic(
                        topic,
                        type_name,
                        [offered_qos(i.qos_profile) for i in publishers],
                        hashes.pop() if len(hashes) == 1 else '',
                    )
                received = int(info.get('received_timestamp') or time.time_ns())
                self._writer.write(topic, data, received, int(info.get('source_timestamp') or received))
            except BagError as exc:
                self._report_failure(exc)

        # rclpy calls a two-argument callback with the MessageInfo; its type hint does not say so.
        subscription = self.create_subscription(message_type, topic, on_message, qos, raw=True)  # type: ignore[arg-type]
        self._recording[topic] = subscription
        self._takers.append((subscription, on_message))

    def _discover(self) -> None:
        for topic, types in self.get_topic_names_and_types():
            if topic in self._recording or topic not in self._wanted or not types:
                continue
            publishers = self.get_publishers_info_by_topic(topic)
            if not publishers:
                continue
            reliable = all(p.qos_profile.reliability == ReliabilityPolicy.RELIABLE for p in publishers)
            latched = all(p.qos_profile.durability == DurabilityPolicy.TRANSIENT_LOCAL for p in publishers)
            qos = QoSProfile(
                depth=READER_DEPTH,
                reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
                durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE,
            )
            try:
                self._subscribe(topic, types[0], qos)
            except BagError as exc:
                self._recording[topic] = None  # do not try again every period
                self.get_logger().warn(f'not recording {topic}: {exc}')
        if self._record_parameters:
            self._fetch_parameters()

    def _report_failure(self, exc: BagError) -> None:
        self.get_logger().error(f'recording stopped after {sum(self._writer.counts().values())} messages: {exc}')

    @property
    def failure(self) -> str | None:
        """Why the bag ended early (a write failed), or None."""
        return self._writer.failure

    def matched_publishers(self) -> dict[str, int]:
        """Per recorded topic, the publishers this recorder's subscription has matched."""
        return {topic: sub.get_publisher_count() for topic, sub in sorted(self._recording.items()) if sub is not None}

    def _on_status(self, request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        response.success = True
        response.message = yaml.safe_dump(
            {
                'bag': str(self.bag_path),
                'messages': self._writer.counts(),
                'matched_publishers': self.matched_publishers(),
                **({'error': self._writer.failure} if self._writer.failure else {}),
            },
            default_flow_style=True,
            width=1_000_000,
        ).strip()
        return response

    # -- parameters ---------------------------------------------------------------------------

    def _fetch_parameters(self) -> None:
        """Ask every node that offers parameter services, once, for its parameters.

        Only nodes whose list/get parameter services are in the graph are asked, through two
        clients made for the request and destroyed when it ends (answered, or after
        PARAMETER_FETCH_TIMEOUT_S). Nodes without them - the ``ros2`` CLI's daemon and the
        node every ``ros2`` command makes - cost a graph query per period, never a client.
        Hidden nodes (a leading ``_``, as ``ros2 node list`` hides them) are not asked.
        """
        now = time.monotonic()
        for fetch in [f for f in self._fetches.values() if f.deadline < now]:
            self._end_fetch(fetch)
            self._parameter_nodes.discard(fetch.node)  # gone or too slow: ask again if it is still there
        if len(self._fetches) >= MAX_PARAMETER_FETCHES:
            return
        for node_name, namespace in self.get_node_names_and_namespaces():
            full = namespace.rstrip('/') + '/' + node_name
            if full in self._parameter_nodes or node_name.startswith('_') or node_name in (self.get_name(), *OBSERVERS):
                continue
            try:
                services = {name for name, _ in self.get_service_names_and_types_by_node(node_name, namespace)}
            except NodeNameNonExistentError:
                continue  # gone since the node list was read
            if not {f'{full}/list_parameters', f'{full}/get_parameters'} <= services:
                continue  # no parameter services (yet): look again next period, with no client
            self._parameter_nodes.add(full)
            fetch = _ParameterFetch(
                full,
                self.create_client(ListParameters, f'{full}/list_parameters'),
                self.create_client(GetParameters, f'{full}/get_parameters'),
                now + PARAMETER_FETCH_TIMEOUT_S,
            )
            self._fetches[full] = fetch
            fetch.lister.call_async(ListParameters.Request()).add_done_callback(
                lambda future, fetch=fetch: self._got_names(fetch, future)
            )
            if len(self._fetches) >= MAX_PARAMETER_FETCHES:
                return

    def _end_fetch(self, fetch: _ParameterFetch) -> None:
        if self._fetches.get(fetch.node) is fetch:
            del self._fetches[fetch.node]
            self.destroy_client(fetch.lister)
            self.destroy_client(fetch.getter)

    def _got_names(self, fetch: _ParameterFetch, future: Future) -> None:
        if self._fetches.get(fetch.node) is not fetch or future.result() is None:
            return
        names = sorted(future.result().result.names)
        fetch.getter.call_async(GetParameters.Request(names=names)).add_done_callback(
            lambda values: self._got_values(fetch, names, values)
        )

    def _got_values(self, fetch: _ParameterFetch, names: list[str], future: Future) -> None:
        if self._fetches.get(fetch.node) is not fetch or future.result() is None:
            return
        self._end_fetch(fetch)
        full = fetch.node
        values = {
            name: plain(parameter_value_to_python(v)) for name, v in zip(names, future.result().values, strict=True)
        }
        text = yaml.safe_dump(values, sort_keys=True)
        self._writer.set_custom_data(f'parameters/{full.lstrip("/")}', text)
        if self._writer.failure is not None:
            return
        try:
            self._writer.add_metadata(f'parameters/{full.lstrip("/")}', {'yaml': text})
        except BagError as exc:
            self._report_failure(exc)
            return
        self.get_logger().info(f'recorded the {len(values)} parameters of {full}')

    def take_all(self, limit: int = 10_000) -> int:
        """Take and write every message waiting on every subscription, queue by queue.

        Much cheaper per message than an executor callback, and it empties each queue in turn,
        so no topic starves while the graph runs faster than one callback per message allows.
        """
        taken = 0
        for subscription, write in self._takers:
            while taken < limit:
                message = take(subscription, raw=True)
                if message is None:
                    break
                write(*message)
                taken += 1
        return taken

    def drain(self, executor: SingleThreadedExecutor, quiet_s: float = 0.5, limit_s: float = 30.0) -> None:
        """Write what has arrived but is not yet written, until nothing new comes for ``quiet_s``."""
        deadline = time.monotonic() + limit_s
        quiet_since = time.monotonic()
        written = sum(self._writer.counts().values())
        while time.monotonic() < deadline and time.monotonic() - quiet_since < quiet_s:
            self.take_all()
            executor.spin_once(timeout_sec=0.01)
            now_written = sum(self._writer.counts().values())
            if now_written != written:
                written = now_written
                quiet_since = time.monotonic()

    def close(self) -> None:
        try:
            metadata = self._writer.close()
        except BagError:
            metadata = {'message_count': sum(self._writer.counts().values())}
        # After a signal the context is gone and the logger cannot reach /rosout: say it plainly.
        if self._writer.failure is None:
            print(
                f'[bag_recorder] bag complete: {metadata["message_count"]} messages in {self.bag_path}',
                file=sys.stderr,
                flush=True,
            )
        else:
            print(
                f'[bag_recorder] bag incomplete: {metadata["message_count"]} messages written before: '
                f'{self._writer.failure}',
                file=sys.stderr,
                flush=True,
            )


def unmatched_topics(status: dict[str, Any], publishers: dict[str, int]) -> list[str]:
    """The topics of ``publishers`` (topic -> publishers seen in the graph) that the recorder
    whose ``~/status`` answered ``status`` (its parsed YAML) has not matched every publisher of yet."""
    matched = status.get('matched_publishers', {})
    return [topic for topic, count in sorted(publishers.items()) if matched.get(topic, 0) < count]


MESSAGE_TYPE = re.compile(r'([a-z][a-z0-9_]*)/msg/([A-Z][A-Za-z0-9]*)')


def _import_type(type_name: str) -> Any:
    """The Python message class of 'pkg/msg/Type'; BagError if that package is not installed.

    The name comes from the graph (another process's publisher): only a well-formed message
    type is looked up, and only as ``<pkg>.msg`` - never an arbitrary module.
    """
    match = MESSAGE_TYPE.fullmatch(type_name)
    if match is None:
        msg = f'{type_name!r} is not a message type name (pkg/msg/Type)'
        raise BagError(msg)
    try:
        return getattr(importlib.import_module(f'{match[1]}.msg'), match[2])
    except (ImportError, AttributeError):
        msg = f'message type {type_name!r} is not installed here'
        raise BagError(msg) from None


def main(args: Sequence[str] | None = None) -> None:
    """Record until SIGINT/SIGTERM, then take every message DDS still holds, then finish the bag.

    rclpy's own signal handling would shut the context down at once and drop what the
    subscriptions had received but the node had not yet written; this main drains first.
    """
    init(RECORDER_NODE_NAME, args, signal_handler_options=SignalHandlerOptions.NO)
    stop = threading.Event()
    for signum in (signal.SIGINT, signal.SIGTERM):
        signal.signal(signum, lambda *_: stop.set())
    node: BagRecorder | None = None
    try:
        node = BagRecorder()
        executor = SingleThreadedExecutor()
        executor.add_node(node)
        baseline = os.environ.get(SPIN_ENV) == 'executor'  # one callback per message: the benchmarks'
        while not stop.is_set() and rclpy.ok():
            if baseline:
                executor.spin_once(timeout_sec=0.1)
            elif not node.take_all():
                # Idle: wait a batch period instead of waking on every message - thousands of
                # wake-ups a second would take the CPU the control loop needs.
                stop.wait(BATCH_PERIOD_S)
            executor.spin_once(timeout_sec=0.0)  # timers (discovery), services (status)
        node.drain(executor)
    except ForceControlError as exc:
        print(f'{RECORDER_NODE_NAME}: error: {exc}', file=sys.stderr)
        raise SystemExit(2) from None
    finally:
        if node is not None:
            node.close()
            node.destroy_node()
        rclpy.try_shutdown()
    if node is not None and node.failure is not None:
        raise SystemExit(1)
