"""Building /diagnostics messages (diagnostic_msgs/DiagnosticArray) for the nodes, and logging
the bad messages they ignore."""

from __future__ import annotations

import time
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
    status.values = [KeyValue(key=k, value=f'{v:.6g}' if isinstance(v, float) else str(v)) for k, v in values.items()]
    array.status = [status]
    return array


class IgnoredInput:
    """Bad messages a node ignored: one warning per kind of fault per ``period_s``, all counted.

    rclpy throttles a log call by its place in the code; one place that rejects several kinds
    of fault (an empty array, a NaN) would hide all but the first. This throttles per kind and
    says how many of that kind went unlogged since.
    """

    def __init__(self, node: Node, period_s: float = 5.0) -> None:
        self._logger = node.get_logger()
        self._period_ns = round(period_s * 1e9)
        self._last_ns: dict[str, int] = {}
        self._unlogged: dict[str, int] = {}
        self.count = 0

    def warn(self, kind: str, text: str) -> None:
        self.count += 1
        now = time.monotonic_ns()
        last = self._last_ns.get(kind)
        if last is not None and now - last < self._period_ns:
            self._unlogged[kind] = self._unlogged.get(kind, 0) + 1
            return
        self._last_ns[kind] = now
        unlogged = self._unlogged.pop(kind, 0)
        self._logger.warn(text + (f' ({unlogged} more like it since the last report)' if unlogged else ''))
