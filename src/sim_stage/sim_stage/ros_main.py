"""The Jazzy node main, shared by every node of both packages.

init, spin in a try, stop quietly on Ctrl-C, SIGTERM or an external shutdown, turn a
configuration error into one line on stderr and exit status 2, and always destroy the node
and shut down.
"""

from __future__ import annotations

import math
import os
import sys
import time
from collections.abc import Callable, Sequence
from contextlib import ExitStack

import rclpy
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.node import Node
from rclpy.subscription import Subscription

from sim_stage.errors import StageError

# Between two turns of the executor (timers, services, parameters) the hot loop waits at most
# this long (s): parameter sets and service calls are answered within it.
HOUSEKEEPING_S = 0.005
# FORCE_CONTROL_SPIN=executor spins with rclpy's executor instead (the benchmarks' baseline).
SPIN_ENV = 'FORCE_CONTROL_SPIN'


def _next_timer_s(node: Node) -> float:
    waits = [t.time_until_next_call() for t in node.timers if not t.is_canceled()]
    due = [w for w in waits if w is not None]
    return max(0.0, min(due) / 1e9) if due else math.inf


def spin_hot(node: Node, executor: SingleThreadedExecutor) -> None:
    """Spin ``node`` until its context shuts down (see :func:`_spin_hot`)."""
    try:
        _spin_hot(node, executor)
    except Exception:
        # SIGINT/SIGTERM shut the context down from a signal handler, which can land inside an
        # rclpy call of this loop and surface as that call's error: that is the shutdown.
        deadline = time.monotonic() + 1.0
        while node.context.ok() and time.monotonic() < deadline:
            time.sleep(0.01)
        if node.context.ok():
            raise


def _spin_hot(node: Node, executor: SingleThreadedExecutor) -> None:
    """Spin ``node`` with its subscriptions served the moment data arrives.

    rclpy's executor rebuilds a wait set of every entity of the node (parameter services,
    timers, ...) for each callback: about 0.15 ms of Python per message here. This loop waits
    on the node's subscriptions alone (its data, and /clock under use_sim_time), takes every
    waiting message and calls the callbacks directly, and turns the executor only when a timer
    is due, or every HOUSEKEEPING_S for services and parameters.
    """
    context = node.context
    assert context.handle is not None
    subscriptions: list[Subscription] = []
    wait_set = None
    housekeeping = time.monotonic() + HOUSEKEEPING_S
    while context.ok():
        if wait_set is None:  # at start, and after each executor turn (/clock may have come)
            subscriptions = list(node.subscriptions)
            wait_set = _rclpy.WaitSet(len(subscriptions), 0, 0, 0, 0, 0, context.handle) if subscriptions else None
        timeout_s = min(_next_timer_s(node), housekeeping - time.monotonic())
        if timeout_s > 0 and wait_set is not None:
            with ExitStack() as handles:
                handles.enter_context(context.handle)
                for subscription in subscriptions:
                    handles.enter_context(subscription.handle)
                wait_set.clear_entities()
                for subscription in subscriptions:
                    wait_set.add_subscription(subscription.handle)
                wait_set.wait(round(timeout_s * 1e9))
            for subscription in subscriptions:
                while True:
                    with subscription.handle:
                        taken = subscription.handle.take_message(subscription.msg_type, subscription.raw)
                    if taken is None:
                        break
                    subscription.callback(taken[0])
        elif timeout_s > 0:
            time.sleep(timeout_s)  # no subscription: only timers and services
        now = time.monotonic()
        if now >= housekeeping or _next_timer_s(node) <= 0:
            executor.spin_once(timeout_sec=0.0)
            housekeeping = now + HOUSEKEEPING_S
            if list(node.subscriptions) != subscriptions:
                wait_set = None


def run_node(factory: Callable[[], Node], name: str, args: Sequence[str] | None = None,
             errors: tuple[type[Exception], ...] = (StageError,)) -> None:
    """Run the node ``factory()`` makes until shutdown (SIGINT and SIGTERM included).

    ``errors`` are configuration errors: one line on stderr, exit status 2.
    """
    rclpy.init(args=None if args is None else list(args))
    node: Node | None = None
    try:
        node = factory()
        executor = SingleThreadedExecutor()
        executor.add_node(node)
        if os.environ.get(SPIN_ENV, 'hot') == 'executor':
            executor.spin()  # the plain rclpy way: the benchmarks' baseline
        else:
            spin_hot(node, executor)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except errors as exc:
        print(f'{name}: error: {exc}', file=sys.stderr)
        raise SystemExit(2) from None
    except Exception:
        # A signal shuts the context down under a running callback, whose publish then fails:
        # that is the shutdown, not an error. Anything while the context is alive is.
        if rclpy.ok():
            raise
    finally:
        if node is not None:
            close = getattr(node, 'close', None)
            if callable(close):
                close()
            node.destroy_node()
        rclpy.try_shutdown()
