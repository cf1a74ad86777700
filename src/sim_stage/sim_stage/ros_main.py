"""The Jazzy node main, shared by every node of both packages.

init, spin in a try, stop quietly on Ctrl-C, SIGTERM or an external shutdown, turn a
configuration error into one line on stderr and exit status 2, and always destroy the node
and shut down.
"""

from __future__ import annotations

import sys
from collections.abc import Callable, Sequence

import rclpy
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node

from sim_stage.errors import StageError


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
        executor.spin()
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
