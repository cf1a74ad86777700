"""``force_param``: ``ros2 param`` for a machine without the ros2 CLI (a pip venv).

    force_param list NODE
    force_param get NODE NAME
    force_param set NODE NAME VALUE      # VALUE is YAML: 0.5, ttc, true, [1.0, 2.0]
    force_param describe NODE NAME
    force_param call SERVICE             # a std_srvs/Trigger: ~/reset, ~/tare, /bag_recorder/status

It goes through the node's standard parameter services, exactly as ``ros2 param`` does, so
a rejected value prints the node's reason and exits 1; ``call`` is ``ros2 service call
SERVICE std_srvs/srv/Trigger`` and exits 1 when the service answers success = false.
It joins the graph with its data over UDP (force_control.ros.transport: a newcomer over
shared memory can stall the running loop's publishes for a third of a second).
"""

from __future__ import annotations

import argparse
import re
import sys
from collections.abc import Sequence
from typing import Any

import rclpy
import yaml
from rclpy.node import Node
from rclpy.parameter import Parameter, parameter_value_to_python
from rclpy.parameter_client import AsyncParameterClient
from std_srvs.srv import Trigger

from force_control.ros.transport import join_without_shared_memory


def _wait(node: Node, future: Any, timeout_s: float) -> Any:
    rclpy.spin_until_future_complete(node, future, timeout_sec=timeout_s)
    if not future.done():
        msg = f'no answer within {timeout_s:g} s'
        raise TimeoutError(msg)
    return future.result()


def call(node: Node, service: str, timeout_s: float) -> int:
    client = node.create_client(Trigger, service)
    if not client.wait_for_service(timeout_sec=timeout_s):
        print(f'force_param: error: service {service!r} not found within {timeout_s:g} s', file=sys.stderr)
        return 2
    response = _wait(node, client.call_async(Trigger.Request()), timeout_s)
    print(response.message, file=sys.stdout if response.success else sys.stderr)
    return 0 if response.success else 1


# rclpy's own range check runs before the node's and words it its way.
_RCLPY_RANGE = re.compile(
    r'^Parameter (?P<name>\S+) out of range\.? Min: (?P<min>\S+), Max: (?P<max>\S+), value: (?P<value>\S+)$'
)


def rejection(node: Node, client: AsyncParameterClient, args: argparse.Namespace, reason: str) -> str:
    """The node's reason for refusing a value; rclpy's range refusal in the nodes' own words
    (the value, then what is accepted, as the node's descriptor says it)."""
    found = _RCLPY_RANGE.match(reason)
    if found is None:
        return reason
    accepted = f'[{found["min"]}, {found["max"]}]'
    try:
        described = _wait(node, client.describe_parameters([args.name]), args.timeout).descriptors[0]
        accepted = described.additional_constraints or accepted
    except TimeoutError:
        pass
    return f'{found["name"]} = {found["value"]} is out of range; accepted: {accepted}'


def run(args: argparse.Namespace) -> int:
    node = rclpy.create_node('force_param')
    try:
        if args.command == 'call':
            return call(node, args.service, args.timeout)
        target = args.node.lstrip('/')
        client = AsyncParameterClient(node, target)
        if not client.wait_for_services(timeout_sec=args.timeout):
            print(
                f'force_param: error: node {args.node!r} not found within {args.timeout:g} s (no parameter services)',
                file=sys.stderr,
            )
            return 2
        if args.command == 'list':
            result = _wait(node, client.list_parameters(), args.timeout)
            print('\n'.join(sorted(result.result.names)))
        elif args.command == 'get':
            result = _wait(node, client.get_parameters([args.name]), args.timeout)
            print(parameter_value_to_python(result.values[0]))
        elif args.command == 'describe':
            result = _wait(node, client.describe_parameters([args.name]), args.timeout)
            described = result.descriptors[0]
            print(f'{described.name}: {described.description}')
            if described.read_only:
                print('read-only: set it at start-up (--params-file or -p)')
        else:
            value = yaml.safe_load(args.value)
            result = _wait(node, client.set_parameters([Parameter(args.name, value=value)]), args.timeout)
            outcome = result.results[0]
            if not outcome.successful:
                print(f'force_param: rejected: {rejection(node, client, args, outcome.reason)}', file=sys.stderr)
                return 1
            print(f'set {args.name} = {value!r}')
        return 0
    finally:
        node.destroy_node()


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog='force_param', description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    sub = parser.add_subparsers(dest='command', required=True)
    for name, help_text in (
        ('list', "list the node's parameters"),
        ('get', 'print one value'),
        ('describe', 'print its description and accepted range'),
        ('set', 'set one value (YAML syntax)'),
        ('call', 'call a std_srvs/Trigger service and print its answer'),
    ):
        command = sub.add_parser(name, help=help_text)
        if name == 'call':
            command.add_argument('service', help='service name, e.g. /outer_force_controller/reset')
        else:
            command.add_argument('node', help='node name, e.g. /outer_force_controller')
        command.add_argument('--timeout', type=float, default=5.0, help='seconds to wait for the node (default 5)')
        if name not in ('list', 'call'):
            command.add_argument('name', help='parameter name, e.g. k_f')
        if name == 'set':
            command.add_argument('value', help='new value in YAML syntax, e.g. 0.5 or ttc')
    args = parser.parse_args(argv)
    join_without_shared_memory()  # so that no node of the loop stalls opening a port for us
    rclpy.init()
    try:
        return run(args)
    except TimeoutError as exc:
        print(f'force_param: error: {exc}', file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 130
    finally:
        rclpy.try_shutdown()


if __name__ == '__main__':
    sys.exit(main())
