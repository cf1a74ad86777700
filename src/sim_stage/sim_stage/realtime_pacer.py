"""The stage's real-time pacer: a thread that ticks the stage on absolute wall-clock deadlines.

``RealtimePacer`` drives a ``StageNode`` in ``mode: realtime``. Sample n is taken and stamped
at the wall-clock time of tick 0 plus n dt; at each tick the plant advances exactly dt under
the newest command, and a command that has not arrived for the previous sample by then is
counted late (it is applied at the next tick). With no command for ``command_timeout_ms`` the
servo is commanded to rest, counted missing while a commander is attached. The thread and the
node's executor share the node's lock: it guards the stage, the window's stats and the
newest command.
"""

from __future__ import annotations

import sys
import threading
import time
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from sim_stage.stage_node import StageNode


class RealtimePacer:
    """Paces ``node.stage`` from ``start()`` until ``close()``."""

    def __init__(self, node: StageNode, command_timeout_ns: int) -> None:
        self._node = node
        self._command_timeout_ns = command_timeout_ns
        self._command_m_per_s = node.stage.rest_command()  # m/s, or m for a position servo
        self._echo: int | None = None  # the sample the newest command answers
        self._arrival_ns = 0  # monotonic
        self._answerable = False  # the current sample is one a command will echo
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._pace, name='sim_stage_pacing', daemon=True)

    def start(self) -> None:
        # The pacing thread and the executor share the GIL: hand it over every 0.1 ms, not
        # every 5 ms (Python's default), or a busy executor delays ticks by whole milliseconds.
        sys.setswitchinterval(1e-4)
        self._thread.start()

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=2.0)

    # -- commands (callers hold the node's lock) ------------------------------------------------

    def hold(self, command_m_per_s: float, arrival_ns: int) -> None:
        """A command (m/s) that answers no sample (the controller's safe-stop zero): applied
        from the next tick, and it keeps the servo from timing out."""
        self._command_m_per_s = command_m_per_s
        self._arrival_ns = arrival_ns

    def answer(self, command_m_per_s: float, index: int | None, arrival_ns: int) -> None:
        """The command (m/s) for sample ``index`` (None: unknown), arrived at ``arrival_ns`` (monotonic)."""
        self._command_m_per_s = command_m_per_s
        self._echo = index
        self._arrival_ns = arrival_ns

    # -- the thread -------------------------------------------------------------------------------

    def _pace(self) -> None:
        """Tick on absolute deadlines: the plant always advances exactly dt per tick."""
        try:
            self._pace_until_stopped()
        except Exception:  # a shutdown may race the last publish; anything else is a bug
            if self._node.context.ok() and not self._stop.is_set():
                raise

    def _pace_until_stopped(self) -> None:
        node = self._node
        stage = node.stage
        period = stage.dt_ns
        with node.lock:
            # The ticks follow absolute deadlines from here: sample n is taken at the wall-clock
            # time of tick 0 plus n dt, and stamped so.
            stage.restamp(node.get_clock().now().nanoseconds)
            deadline = time.monotonic_ns() + period
            self._publish_current()
        while not self._stop.is_set():
            delay = deadline - time.monotonic_ns()
            if delay > 0:
                time.sleep(delay / 1e9)
            now = time.monotonic_ns()
            attached = node.command_sub.get_publisher_count() > 0
            with node.lock:
                stats = node.stats
                stats.jitters_ns.append(now - deadline)
                command = self._command_m_per_s
                if attached and self._answerable and self._echo != stage.index:
                    stats.late += 1  # the answer to the last sample has not arrived
                if now - self._arrival_ns > self._command_timeout_ns:
                    command = stage.rest_command()  # no controller, or one that stopped: bring the servo to rest
                    if attached:
                        stats.missing += 1
                stage.advance(command)
                self._publish_current()
            deadline += period

    def _publish_current(self) -> None:
        sample = self._node.publish_current()
        self._answerable = not sample.dropped and self._node.commands_echo_samples
