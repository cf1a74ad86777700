"""Pins what force_control.ros.rclpy_internals relies on in rclpy's private parts.

If an rclpy release changes one of them, the failure is here, named, not a hang or a wrong
value in the hot loop.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import pytest
import rclpy
from rclpy.context import Context
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message, serialize_message
from std_msgs.msg import Float64MultiArray

from force_control.ros.rclpy_internals import (
    RCLError,
    WaitSet,
    fire_timer_entered,
    parameter_overrides,
    raw_publisher,
    raw_subscription_count,
    take,
    take_entered,
    timer_wait_entered,
    wants_message_info,
)

QOS = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)


class Graph:
    """A private context with one node: all these pins need of a graph."""

    def __init__(self, context: Context) -> None:
        self.context = context
        self.probe = Node('pinning', context=context)

    def spin_until(self, predicate: Callable[[], bool], timeout_s: float) -> bool:
        deadline = time.monotonic() + timeout_s
        while not predicate():
            if time.monotonic() > deadline:
                return False
            rclpy.spin_once(self.probe, timeout_sec=0.01)
        return True


@contextmanager
def graph() -> Iterator[Graph]:
    context = Context()
    rclpy.init(context=context)
    g = Graph(context)
    try:
        yield g
    finally:
        g.probe.destroy_node()
        rclpy.try_shutdown(context=context)


def test_take_returns_each_waiting_message_once_raw_or_not_and_none_when_empty() -> None:
    with graph() as g:
        publisher = g.probe.create_publisher(Float64MultiArray, 'pinned', QOS)
        raw = g.probe.create_subscription(Float64MultiArray, 'pinned', lambda m: None, QOS, raw=True)
        typed = g.probe.create_subscription(Float64MultiArray, 'pinned', lambda m: None, QOS)
        assert g.spin_until(lambda: publisher.get_subscription_count() == 2, 10.0)
        assert take(raw, raw=True) is None
        publisher.publish(Float64MultiArray(data=[1.5]))
        publisher.publish(Float64MultiArray(data=[2.5]))
        deadline = time.monotonic() + 10.0
        taken: list[Any] = []
        while len(taken) < 2 and time.monotonic() < deadline:
            got = take(raw, raw=True)
            if got is not None:
                taken.append(got)
        assert [list(deserialize_message(bytes(m), Float64MultiArray).data) for m, _ in taken] == [[1.5], [2.5]]
        assert isinstance(taken[0][1], dict) and 'source_timestamp' in taken[0][1], 'the message info'
        while (typed_message := take(typed, raw=False)) is None and time.monotonic() < deadline:
            pass
        assert typed_message is not None and list(typed_message[0].data) == [1.5]
        with typed.handle:
            entered = take_entered(typed.handle, typed.msg_type, False)
        assert entered is not None and list(entered[0].data) == [2.5]
        assert take(raw, raw=True) is None and take(typed, raw=False) is None


def test_raw_publisher_publishes_the_bytes_as_publish_does() -> None:
    with graph() as g:
        publisher = g.probe.create_publisher(Float64MultiArray, 'pinned_raw', QOS)
        subscription = g.probe.create_subscription(Float64MultiArray, 'pinned_raw', lambda m: None, QOS)
        assert g.spin_until(lambda: publisher.get_subscription_count() == 1, 10.0)
        raw_publisher(publisher)(serialize_message(Float64MultiArray(data=[3.5])))
        deadline = time.monotonic() + 10.0
        while (taken := take(subscription, raw=False)) is None and time.monotonic() < deadline:
            pass
        assert taken is not None and list(taken[0].data) == [3.5]


def test_raw_subscription_count_counts_as_get_subscription_count_does() -> None:
    with graph() as g:
        publisher = g.probe.create_publisher(Float64MultiArray, 'pinned_count', QOS)
        count = raw_subscription_count(publisher)
        assert count() == 0
        g.probe.create_subscription(Float64MultiArray, 'pinned_count', lambda m: None, QOS)
        assert g.spin_until(lambda: count() == 1, 10.0)
        assert publisher.get_subscription_count() == 1


def test_a_wait_set_over_one_subscription_wakes_when_it_has_a_message() -> None:
    with graph() as g:
        publisher = g.probe.create_publisher(Float64MultiArray, 'pinned_wait', QOS)
        subscription = g.probe.create_subscription(Float64MultiArray, 'pinned_wait', lambda m: None, QOS, raw=True)
        assert g.spin_until(lambda: publisher.get_subscription_count() == 1, 10.0)
        wait_set = WaitSet(g.context, subscriptions=1)
        with subscription.handle:
            wait_set.wait(0, subscriptions=[subscription.handle])
            assert wait_set.ready('subscription') == []
            publisher.publish(Float64MultiArray(data=[1.0]))
            ready: list[int] = []
            deadline = time.monotonic() + 10.0
            while not ready and time.monotonic() < deadline:
                wait_set.wait(100_000_000, subscriptions=[subscription.handle])
                ready = wait_set.ready('subscription')
            assert ready == [subscription.handle.pointer]


def test_wants_message_info_follows_the_callbacks_signature() -> None:
    with graph() as g:
        plain = g.probe.create_subscription(Float64MultiArray, 'pinned_info', lambda m: None, QOS)
        with_info = g.probe.create_subscription(Float64MultiArray, 'pinned_info', lambda m, info: None, QOS)
        assert (wants_message_info(plain), wants_message_info(with_info)) == (False, True)


def test_an_entered_timer_says_when_it_is_due_and_firing_marks_it_called() -> None:
    with graph() as g:
        timer = g.probe.create_timer(0.05, lambda: None)
        with timer.handle:
            first = timer_wait_entered(timer.handle)
            assert first is not None and 0 < first <= 50_000_000
            deadline = time.monotonic() + 10.0
            while (timer_wait_entered(timer.handle) or 0) > 0 and time.monotonic() < deadline:
                time.sleep(0.01)
            assert (timer_wait_entered(timer.handle) or 1) <= 0, 'the timer never came due'
            fire_timer_entered(timer.handle)
            assert (timer_wait_entered(timer.handle) or 0) > 0, 'fired: its next call is a period on'
            timer.cancel()
            assert timer_wait_entered(timer.handle) is None, 'canceled: never due'


def test_parameter_overrides_hold_names_nobody_declared() -> None:
    with graph() as g:
        node = Node(
            'pinned_overrides',
            context=g.context,
            parameter_overrides=[Parameter('k_ff', value=1.0), Parameter('k_f', value=0.5)],
        )
        node.declare_parameter('k_f', 0.1)
        overrides = parameter_overrides(node)
        assert set(overrides) >= {'k_ff', 'k_f'} and not node.has_parameter('k_ff')


def test_rcl_refuses_a_malformed_params_file_with_rcl_error(tmp_path: Path) -> None:
    bad = tmp_path / 'bad.yaml'
    bad.write_text('node:\n  ros__parameters: [1, 2\n')
    context = rclpy.context.Context()
    with pytest.raises(RCLError):
        rclpy.init(args=['--ros-args', '--params-file', str(bad)], context=context)
    rclpy.try_shutdown(context=context)
