"""Stand-ins for the ``ros2`` command-line tools, as plain rclpy processes.

The real ``ros2`` CLI is not installable here; what it puts on a graph is: a long-lived daemon
node (``_ros2cli_daemon_<domain>_<hash>``) with no parameter services, and, for every command,
a new Python process with a node of its own (``_ros2cli_<pid>``, also without parameter
services) that makes one call and exits. Each verb below does what its ``ros2`` namesake does
on the graph::

    python cli_like.py daemon                       # until SIGINT/SIGTERM
    python cli_like.py param-get NODE NAME          # ros2 param get
    python cli_like.py param-set NODE NAME YAML     # ros2 param set (the value typed as the CLI types it)
    python cli_like.py param-describe NODE NAME     # ros2 param describe
    python cli_like.py service-call SERVICE         # ros2 service call SERVICE std_srvs/srv/Trigger
    python cli_like.py topic-echo-once TOPIC        # ros2 topic echo --once (its type from the graph)
    python cli_like.py param-node NODE NAME         # a short-lived node WITH parameter services (an rclpy script)

Each prints one line and exits 0 on success, 1 on failure (timeouts included).
"""

from __future__ import annotations

import faulthandler
import os
import signal
import sys
import time
from typing import Any

import rclpy
from rcl_interfaces.msg import Parameter as ParameterMsg
from rcl_interfaces.srv import DescribeParameters, GetParameters, SetParameters
from rclpy.node import Node
from rclpy.parameter import get_parameter_value, parameter_value_to_python
from std_srvs.srv import Trigger

from force_control_bags.ros.message_types import message_class

TIMEOUT_S = 10.0


def call(node: Node, service_type: type, name: str, request: object) -> object | None:
    client = node.create_client(service_type, name)
    if not client.wait_for_service(timeout_sec=TIMEOUT_S):
        return None
    future = client.call_async(request)
    rclpy.spin_until_future_complete(node, future, timeout_sec=TIMEOUT_S)
    return future.result()


def main(argv: list[str]) -> int:
    verb, *args = argv
    faulthandler.register(signal.SIGUSR1)  # a process that hangs prints where, as the nodes do
    if verb == 'daemon':
        rclpy.init()
        domain = os.environ.get('ROS_DOMAIN_ID', '0')
        node = Node(f'_ros2cli_daemon_{domain}_{os.getpid():x}', start_parameter_services=False)
        stop = False

        def on_signal(*_: object) -> None:
            nonlocal stop
            stop = True

        signal.signal(signal.SIGINT, on_signal)
        signal.signal(signal.SIGTERM, on_signal)
        while not stop:
            rclpy.spin_once(node, timeout_sec=0.1)
        node.destroy_node()
        rclpy.try_shutdown()
        return 0
    rclpy.init()
    if verb == 'param-node':
        node = Node(f'param_script_{os.getpid()}')
    else:
        node = Node(f'_ros2cli_{os.getpid()}', start_parameter_services=False)
    try:
        if verb in ('param-get', 'param-node'):
            target, name = args
            response = call(node, GetParameters, f'{target}/get_parameters', GetParameters.Request(names=[name]))
            if response is None:
                print('timed out')
                return 1
            print(parameter_value_to_python(response.values[0]))  # type: ignore[attr-defined]
            return 0
        if verb == 'param-set':
            target, name, text = args
            # ros2 param set types the value with rclpy's get_parameter_value, as here.
            parameter = ParameterMsg(name=name, value=get_parameter_value(text))
            response = call(
                node, SetParameters, f'{target}/set_parameters', SetParameters.Request(parameters=[parameter])
            )
            if response is None:
                print('timed out')
                return 1
            result = response.results[0]  # type: ignore[attr-defined]
            print('Set parameter successful' if result.successful else f'Setting parameter failed: {result.reason}')
            return 0  # as ros2 param set: 0 even when the node refused the value
        if verb == 'param-describe':
            target, name = args
            response = call(
                node, DescribeParameters, f'{target}/describe_parameters', DescribeParameters.Request(names=[name])
            )
            if response is None:
                print('timed out')
                return 1
            print(response.descriptors[0])  # type: ignore[attr-defined]
            return 0
        if verb == 'service-call':
            (service,) = args
            response = call(node, Trigger, service, Trigger.Request())
            if response is None:
                print('timed out')
                return 1
            print(response)
            return 0
        if verb == 'topic-echo-once':
            (topic,) = args
            # As ros2 topic echo does: the type from the graph, then a subscription of it.
            deadline = time.monotonic() + TIMEOUT_S
            types: list[str] = []
            while not types and time.monotonic() < deadline:
                types = dict(node.get_topic_names_and_types()).get(topic, [])
                rclpy.spin_once(node, timeout_sec=0.05)
            if not types:
                print('timed out')
                return 1
            received: list[Any] = []
            node.create_subscription(message_class(types[0]), topic, received.append, 10)
            while not received and time.monotonic() < deadline:
                rclpy.spin_once(node, timeout_sec=0.05)
            print(received[0] if received else 'timed out')
            return 0 if received else 1
        print(f'unknown verb {verb!r}', file=sys.stderr)
        return 2
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == '__main__':
    raise SystemExit(main(sys.argv[1:]))
