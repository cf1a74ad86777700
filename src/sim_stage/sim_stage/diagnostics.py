"""Building /diagnostics messages (diagnostic_msgs/DiagnosticArray) for the nodes."""

from __future__ import annotations

from collections.abc import Mapping

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.node import Node


def make_diagnostics(
    node: Node, name: str, level: bytes, message: str, values: Mapping[str, object]
) -> DiagnosticArray:
    """A one-status DiagnosticArray stamped with the node's clock."""
    array = DiagnosticArray()
    array.header.stamp = node.get_clock().now().to_msg()
    status = DiagnosticStatus(level=level, name=name, message=message, hardware_id=node.get_name())
    status.values = [KeyValue(key=k, value=f'{v:.6g}' if isinstance(v, float) else str(v))
                     for k, v in values.items()]
    array.status = [status]
    return array
