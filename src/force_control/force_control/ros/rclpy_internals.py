"""The rclpy internals the nodes rely on, in one place, each with why the public API is not enough.

rclpy 7.1 (Jazzy) offers no public way to do these, and its own executor does each of them
the same way; the rclpy version is pinned in requirements.txt and src/force_control/test/test_rclpy_internals.py
pins the behaviour every function here relies on, so an rclpy that changes it fails there
first, by name, instead of somewhere in the hot loop.

- :func:`take`: a subscription's next waiting message without an executor. The public API
  delivers messages only through executor callbacks, one per spin (0.15 ms of Python each);
  the controller must look at *every* waiting sample at once (only the newest is controlled),
  and the recorder must empty its queues faster than one callback per message.
- :class:`WaitSet`: wait on chosen subscriptions (and, separately, services and clients)
  alone. The executor's wait set holds every entity of every node (a dozen parameter services
  each) and is rebuilt on every spin.
- :func:`wants_message_info`: whether a subscription's callback takes (message, info) - what
  the executor decides from the same attribute before calling it.
- :func:`timer_wait_entered`, :func:`fire_timer_entered`: how long until a timer is due, and
  mark a due timer as called, as the executor does before its callback, so the hot loop can
  run timers without spinning the executor - through the timer's handle the loop holds
  entered, without ``Timer``'s handle guard per call (each a context manager's enter and exit,
  several calls a tick).
- :func:`raw_publisher`: a publisher's CDR publish without ``Publisher.publish``'s type check
  and handle guard per message (half the call's cost: about 10 us a message under load, at
  two messages a millisecond per node). The nodes publish only from their one thread and
  destroy their publishers only with the node.
- :func:`raw_subscription_count`: a publisher's matched count, likewise without the guard.
- :func:`parameter_overrides`: the overrides (params files, ``-p``) a node was started with.
  rclpy keeps an override for a name that no one declares and says nothing; the nodes refuse
  such a name (a typo would otherwise run on the default), which needs the list.
- :data:`RCLError`: the error rcl raises for bad ``--ros-args``; not exported publicly.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.node import Node
from rclpy.publisher import Publisher
from rclpy.subscription import Subscription

RCLError: type[Exception] = _rclpy.RCLError


def take(subscription: Subscription, raw: bool) -> tuple[Any, Any] | None:
    """The next waiting message of ``subscription`` and its info (``raw``: CDR bytes), or None."""
    with subscription.handle:
        taken: tuple[Any, Any] | None = subscription.handle.take_message(subscription.msg_type, raw)
    return taken


def take_entered(handle: Any, msg_type: Any, raw: bool) -> tuple[Any, Any] | None:
    """:func:`take` from a subscription handle the caller holds entered (the hot loop), or of a
    subscription that lives as long as its node (the controller's wrench): no enter and exit
    per message."""
    taken: tuple[Any, Any] | None = handle.take_message(msg_type, raw)
    return taken


def wants_message_info(subscription: Subscription) -> bool:
    """Whether the subscription's callback takes (message, message info)."""
    return bool(subscription._callback_type is Subscription.CallbackType.WithMessageInfo)


def raw_publisher(publisher: Publisher) -> Callable[[bytes], None]:
    """Publish CDR bytes on ``publisher`` (what ``publisher.publish(data)`` does for bytes)."""
    publish: Callable[[bytes], None] = publisher.handle.publish_raw
    return publish


def timer_wait_entered(handle: Any) -> int | None:
    """ns until the timer of ``handle`` (held entered by the caller) is due, negative if overdue;
    None if it is canceled (or has no next call)."""
    if handle.is_timer_canceled():
        return None
    wait: int | None = handle.time_until_next_call()
    return wait


def raw_subscription_count(publisher: Publisher) -> Callable[[], int]:
    """How many subscriptions ``publisher`` has matched, without ``get_subscription_count``'s
    handle guard per call (the ground truth asks before each of its 1 kHz publishes); as
    :func:`raw_publisher`, for publishers destroyed only with their node."""
    count: Callable[[], int] = publisher.handle.get_subscription_count
    return count


def fire_timer_entered(handle: Any) -> None:
    """Mark the due timer of ``handle`` (held entered) as called now: its next call is one period
    on; the caller runs its callback."""
    handle.call_timer()


def parameter_overrides(node: Node) -> dict[str, Any]:
    """The parameter overrides ``node`` was started with, by name (declared or not): rclpy's own
    dict, which a declaration reads its value from (a value put here is the one declared)."""
    overrides: dict[str, Any] = getattr(node, '_parameter_overrides', {})
    return overrides


class WaitSet:
    """An rcl wait set over chosen entities' handles (which the caller keeps entered)."""

    def __init__(self, context: Any, subscriptions: int = 0, clients: int = 0, services: int = 0) -> None:
        assert context.handle is not None
        self._wait_set = _rclpy.WaitSet(subscriptions, 0, 0, clients, services, 0, context.handle)

    def wait(
        self,
        timeout_ns: int,
        subscriptions: Sequence[Any] = (),
        clients: Sequence[Any] = (),
        services: Sequence[Any] = (),
    ) -> None:
        """Wait up to ``timeout_ns`` for any of the handles given to be ready."""
        wait_set = self._wait_set
        wait_set.clear_entities()
        for handle in subscriptions:
            wait_set.add_subscription(handle)
        for handle in clients:
            wait_set.add_client(handle)
        for handle in services:
            wait_set.add_service(handle)
        wait_set.wait(timeout_ns)

    def ready(self, kind: str) -> list[int]:
        """The pointers (``handle.pointer``) of the ready entities of ``kind``: subscription,
        client or service."""
        ready: list[int] = self._wait_set.get_ready_entities(kind)
        return ready
