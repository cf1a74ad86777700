"""A probe node's view of a running graph: what ``ros2 node``, ``ros2 param`` and ``ros2 service call`` ask.

One implementation for the supervisor and for the tests' graph helper. Every client is made
once per remote node or service and kept for the probe's life (a client per call leaked six
DDS endpoints a call); every wait is bounded and goes through the owner's ``wait``, which
spins the owner's executor and raises on timeout (the supervisor also checks its processes
there).
"""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import yaml
from rcl_interfaces.msg import ParameterDescriptor, ParameterValue, SetParametersResult
from rclpy.client import Client
from rclpy.node import Node
from rclpy.parameter import Parameter, parameter_value_to_python
from rclpy.parameter_client import AsyncParameterClient
from rclpy.qos import qos_profile_sensor_data
from std_srvs.srv import Trigger

from force_control_bags.recorder_params import RECORDER_NODE_NAME
from force_control_bags.recorder_status import unmatched_topics

# wait(predicate, timeout_s, what): return once predicate() holds, raise after timeout_s.
Wait = Callable[[Callable[[], bool], float, str], None]


class GraphProbe:
    """Asks the graph through ``node``, waiting with ``wait``."""

    def __init__(self, node: Node, wait: Wait) -> None:
        self.node = node
        self._wait = wait
        self._parameter_clients: dict[str, AsyncParameterClient] = {}
        self._triggers: dict[str, Client] = {}

    def in_graph(self, name: str) -> bool:
        """A node of that name is in the graph (any namespace)."""
        return any(n == name for n, _ in self.node.get_node_names_and_namespaces())

    def wait_for_message(self, msg_type: Any, topic: str, timeout_s: float, what: str) -> None:
        """Return once a message of ``topic`` arrives. The reader (best effort, so it matches any
        publisher) lives only for the wait: a 1 kHz publisher pays for every reader it has."""
        heard: list[bytes] = []
        subscription = self.node.create_subscription(msg_type, topic, heard.append, qos_profile_sensor_data, raw=True)
        try:
            self._wait(lambda: bool(heard), timeout_s, what)
        finally:
            self.node.destroy_subscription(subscription)

    def publisher_counts(self, topics: Sequence[str]) -> dict[str, int]:
        """How many publishers the graph shows on each topic."""
        return {t: len(self.node.get_publishers_info_by_topic(t)) for t in topics}

    def result(self, future: Any, timeout_s: float, what: str) -> Any:
        self._wait(future.done, timeout_s, what)
        return future.result()

    # -- parameters (as ros2 param does) ------------------------------------------------------

    def parameter_client(self, node_name: str, timeout_s: float) -> AsyncParameterClient:
        client = self._parameter_clients.get(node_name)
        if client is None:
            client = self._parameter_clients[node_name] = AsyncParameterClient(self.node, node_name)
        self._wait(client.services_are_ready, timeout_s, f'{node_name} parameter services')
        return client

    def set_parameters(
        self, node_name: str, values: Mapping[str, Any], timeout_s: float = 10.0
    ) -> list[SetParametersResult]:
        """Set parameters through the node's parameter services; one result per value."""
        future = self.parameter_client(node_name, timeout_s).set_parameters(
            [Parameter(k, value=v) for k, v in values.items()]
        )
        return list(self.result(future, timeout_s, f'{node_name} to set {", ".join(values)}').results)

    def get_parameter_values(
        self, node_name: str, names: Sequence[str], timeout_s: float = 10.0
    ) -> list[ParameterValue]:
        future = self.parameter_client(node_name, timeout_s).get_parameters(list(names))
        return list(self.result(future, timeout_s, f'{node_name} parameters {", ".join(names)}').values)

    def get_parameters(self, node_name: str, names: Sequence[str], timeout_s: float = 10.0) -> list[Any]:
        """The values of ``names`` as Python values."""
        return [parameter_value_to_python(v) for v in self.get_parameter_values(node_name, names, timeout_s)]

    def list_parameters(self, node_name: str, timeout_s: float = 10.0) -> list[str]:
        """Every parameter name of the node, sorted."""
        future = self.parameter_client(node_name, timeout_s).list_parameters()
        return sorted(self.result(future, timeout_s, f'{node_name} parameter list').result.names)

    def describe(self, node_name: str, names: Sequence[str], timeout_s: float = 10.0) -> list[ParameterDescriptor]:
        future = self.parameter_client(node_name, timeout_s).describe_parameters(list(names))
        return list(self.result(future, timeout_s, f'{node_name} descriptors').descriptors)

    # -- services -----------------------------------------------------------------------------

    def trigger(self, service: str, timeout_s: float = 10.0, resend_s: float | None = None) -> Trigger.Response:
        """Call the std_srvs/Trigger ``service`` (``/outer_force_controller/reset``, ...).

        With ``resend_s``, the request is sent again each time that long passes unanswered, and
        the first answer to any of them is taken, until ``timeout_s``: for services whose call
        may be repeated. A server that answers before it has matched a new client's response
        reader loses the answer (the client cannot tell), and on a loaded machine that match can
        take seconds; a busy server answers late, so the earlier requests stay pending too.
        """
        client = self._triggers.get(service)
        if client is None:
            client = self._triggers[service] = self.node.create_client(Trigger, service)
        self._wait(client.service_is_ready, timeout_s, service)
        futures = [client.call_async(Trigger.Request())]
        sent = [time.monotonic()]

        def answered() -> bool:
            if any(f.done() for f in futures):
                return True
            if resend_s is not None and time.monotonic() - sent[0] > resend_s:
                futures.append(client.call_async(Trigger.Request()))
                sent[0] = time.monotonic()
            return False

        try:
            self._wait(answered, timeout_s, f'{service} to answer')
        finally:
            for future in futures:
                if not future.done():
                    client.remove_pending_request(future)
        response: Trigger.Response = next(f for f in futures if f.done()).result()
        return response

    def recorder_status(self, timeout_s: float = 10.0) -> dict[str, Any]:
        """The recorder's ``~/status``: bag path, messages per topic, matched publishers."""
        reply = self.trigger(f'/{RECORDER_NODE_NAME}/status', timeout_s, resend_s=2.0)
        status: dict[str, Any] = yaml.safe_load(reply.message)
        return status

    def recorded(self, topic: str) -> int:
        """Messages of ``topic`` the recorder has written so far."""
        return int(self.recorder_status()['messages'].get(topic, 0))

    def recorder_matched(self, topics: Sequence[str] | None = None) -> bool:
        """The recorder has matched every publisher the graph shows on ``topics`` (default: the
        topics it records); with ``topics`` given (a run's data), each must have a publisher,
        and every node publishing it must have proven the match on its side too."""
        status = self.recorder_status()
        publishers = self.publisher_counts(list(status['matched_publishers']) if topics is None else topics)
        if topics is not None and min(publishers.values(), default=0) == 0:
            return False
        nodes = None if topics is None else self.publishing_nodes(topics)
        return not unmatched_topics(status, publishers, nodes)

    def publishing_nodes(self, topics: Sequence[str]) -> dict[str, int]:
        """How many nodes the graph shows publishing each topic."""
        return {
            t: len({(i.node_namespace, i.node_name) for i in self.node.get_publishers_info_by_topic(t)}) for t in topics
        }
