"""Start, watch and stop the node graph as real processes: a small ``ros2 launch`` of our own.

The graph is config/graph.yaml (sim_stage.graph.spec), the same description the launch
files read. A :class:`Supervisor` starts each node as its own process (its own session, so a
terminal's Ctrl-C reaches the supervisor alone and the nodes are stopped in order), waits for
the graph through the ROS graph API, and stops every process it started with SIGINT, then
SIGTERM, then SIGKILL - also when the caller is interrupted.

Complete bags: each node is started only once the recorder has matched the publishers of the
nodes before it. In lockstep the stage starts paused and is released (``paused`` = false)
once the recorder has matched every publisher, so a bag holds the run from sample 0. A
lockstep graph runs as fast as the CPU lets it and never waits for the recorder, which on a
busy machine falls behind until its queues overflow; so while :meth:`wait_for_messages` runs,
the stage is held (``hold_at_s``) at most RECORDER_WINDOW samples ahead of what the recorder
has written, and nothing is lost however slow the recorder is.

``composed=True`` starts the same nodes as one process instead (``force_graph``,
sim_stage.graph.composed: one executor, intra-process messages), watched and stopped the same way.
"""

from __future__ import annotations

import functools
import math
import os
import shutil
import signal
import subprocess
import sys
import time
from collections.abc import Callable, Iterator, Mapping, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from types import TracebackType
from typing import Any

import rclpy
import yaml
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter, parameter_value_to_python
from rclpy.parameter_client import AsyncParameterClient
from rclpy.signals import SignalHandlerOptions
from std_srvs.srv import Trigger

from force_control.errors import ForceControlError
from force_control.nodes.recorder_node import GRAPH_TOPICS, unmatched_topics
from force_control.protocol import MATCH_SETTLE_S
from sim_stage.graph.spec import RECORDER, STAGE, LaunchNode, default_config_dir, launch_nodes

SUPERVISOR_NODE_NAME = 'force_supervisor'
RECORDER_NICENESS = 10
COMPOSED_NAME = 'force_graph'  # the executable (and log name) of the composed graph
# Lockstep: the stage runs at most this many samples ahead of what the recorder has written -
# well inside the recorder's queues (READER_DEPTH, DATA_HISTORY_DEPTH: 1000).
RECORDER_WINDOW = 500
PACED_TOPICS = tuple(t for t in GRAPH_TOPICS if t not in ('/diagnostics', '/parameter_events'))  # one per sample


def stop_process(process: subprocess.Popen[bytes], sig: int = signal.SIGINT, timeout_s: float = 10.0) -> int | None:
    """Stop ``process`` (its whole process group): ``sig``, then SIGTERM and SIGKILL, each once
    the one before went unanswered for ``timeout_s`` (the first) or 5 s. Its exit status."""
    escalation = [(sig, timeout_s)] + [(s, 5.0) for s in (signal.SIGTERM, signal.SIGKILL) if s != sig]
    for signum, wait_s in escalation:
        if process.poll() is not None:
            break
        try:
            os.killpg(process.pid, signum)
        except ProcessLookupError:
            break
        try:
            process.wait(timeout=wait_s)
        except subprocess.TimeoutExpired:
            continue
    return process.poll()


def next_hold_s(written: int | None, hold_s: float, final_hold_s: float, dt_s: float) -> float | None:
    """Where to move the lockstep stage's ``hold_at_s`` from ``hold_s``, or None to leave it: to
    RECORDER_WINDOW samples past the ``written`` ones the recorder has every message of, in steps
    of a quarter window (not a parameter set per poll), never past ``final_hold_s`` (inf: none).
    ``written`` None: the recorder records none of the run's topics, nothing to wait for."""
    if written is None:
        hold = final_hold_s if math.isfinite(final_hold_s) else 0.0
    else:
        hold = min(final_hold_s, (written + RECORDER_WINDOW) * dt_s)
    step = 0.25 * RECORDER_WINDOW * dt_s
    if hold != hold_s and (written is None or hold >= hold_s + step or hold == final_hold_s):
        return hold
    return None


class SupervisorError(ForceControlError):
    """A node of the graph could not be started, or died, or the graph never became ready."""


@dataclass
class Started:
    spec: LaunchNode
    process: subprocess.Popen[bytes]
    log_path: Path

    def log_tail(self, lines: int = 15) -> str:
        try:
            text = self.log_path.read_text(encoding='utf-8', errors='replace')
        except OSError:
            return ''
        return '\n'.join(text.splitlines()[-lines:])


def executable_path(spec: LaunchNode, bin_dir: Path | None = None) -> Path:
    """Where ``spec``'s executable is: beside this Python, on PATH, or under lib/<package>."""
    prefix = Path(sys.prefix)
    for candidate in (
        (bin_dir or Path(sys.executable).parent) / spec.executable,
        prefix / 'lib' / spec.package / spec.executable,
    ):
        if candidate.is_file() and os.access(candidate, os.X_OK):
            return candidate
    found = shutil.which(spec.executable)
    if found:
        return Path(found)
    msg = f'executable {spec.executable!r} of package {spec.package!r} not found (is the package installed?)'
    raise SupervisorError(msg)


def write_overlay(path: Path, sections: Mapping[str, Mapping[str, Any]]) -> Path:
    """A ROS 2 params file with one ``ros__parameters`` section per node."""
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(
        yaml.safe_dump({node: {'ros__parameters': dict(values)} for node, values in sections.items()}, sort_keys=False)
    )
    return path


class Supervisor:
    """The graph of config/graph.yaml as processes; use as a context manager.

    ``overlay`` (node -> parameters) is written to ``log_dir/overlay.yaml`` and passed after
    every other params file. Logs go to ``log_dir/<node>.log``.
    """

    def __init__(
        self,
        mode: str,
        log_dir: Path,
        *,
        params_files: Sequence[Path] = (),
        overlay: Mapping[str, Mapping[str, Any]] | None = None,
        domain_id: int | None = None,
        config_dir: Path | None = None,
        record: bool = True,
        bin_dir: Path | None = None,
        composed: bool = False,
    ) -> None:
        self.mode = mode
        self.log_dir = Path(log_dir)
        sections = {name: dict(values) for name, values in (overlay or {}).items()}
        if mode == 'lockstep':
            sections.setdefault(STAGE, {})['paused'] = True  # released by start()
        files = list(params_files)
        if sections:
            files.append(write_overlay(self.log_dir / 'overlay.yaml', sections))
        specs = launch_nodes(mode, config_dir or default_config_dir(), files)
        self.specs = [s for s in specs if record or s.name != RECORDER]
        self.composed = composed
        # One process serves the recorder in the same loop as the stage: it cannot fall behind.
        self._paced = mode == 'lockstep' and record and not composed
        self._final_hold_s = float(sections.get(STAGE, {}).get('hold_at_s', 0.0)) or math.inf
        self._dt_s = 0.0
        self._hold_s = 0.0
        self._composition = LaunchNode(  # the one process that runs every node when composed
            name=COMPOSED_NAME, package='force_control', executable=COMPOSED_NAME, params_files=tuple(files)
        )
        self._composition_args = [
            '--mode',
            mode,
            *(a for f in files for a in ('--params-file', str(f))),
            *(['--config-dir', str(config_dir)] if config_dir else []),
            *([] if record else ['--no-record']),
        ]
        self.domain_id = int(os.environ.get('ROS_DOMAIN_ID', '0')) if domain_id is None else domain_id
        self.env = {**os.environ, 'ROS_DOMAIN_ID': str(self.domain_id)}
        self.env.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
        self._bin_dir = bin_dir
        self.started: list[Started] = []
        self._context: Context | None = None
        self._executor: SingleThreadedExecutor | None = None
        self._probe: Node | None = None
        self._triggers: dict[str, Any] = {}  # service -> client
        self._parameter_clients: dict[str, AsyncParameterClient] = {}  # node -> client, for the probe's life
        self._down: dict[str, Started] = {}  # killed on purpose (kill), not yet restarted

    # -- life cycle ---------------------------------------------------------------------------

    def __enter__(self) -> Supervisor:
        return self

    def __exit__(
        self, kind: type[BaseException] | None, value: BaseException | None, traceback: TracebackType | None
    ) -> None:
        self.stop()

    def start(self, timeout_s: float = 60.0, progress: Callable[[str], None] | None = None) -> None:
        """Start every node in order; in lockstep, release the stage once all are matched."""
        self._open_probe()
        recording = any(s.name == RECORDER for s in self.specs)
        # Real time: one after the other, each once the recorder hears the ones before it. In
        # lockstep the paused stage publishes nothing, so all start at once (seconds faster).
        batches = [self.specs] if self.mode == 'lockstep' or self.composed else [[spec] for spec in self.specs]
        for batch in batches:
            for spec in [self._composition] if self.composed else batch:
                self._launch(spec)
                if progress:
                    progress(f'started {spec.name} (pid {self.started[-1].process.pid})')
            for spec in batch:
                self.wait_until(functools.partial(self._in_graph, spec.name), timeout_s, f'{spec.name} to appear')
            if recording:
                self.wait_until(self._recorder_matched, timeout_s, 'the recorder to match every publisher')
        if recording:
            self.spin_for(MATCH_SETTLE_S)
        if self.mode == 'lockstep':
            release: dict[str, Any] = {'paused': False}
            if self._paced:
                self._dt_s = 1.0 / float(self.get_parameters(STAGE, ['rate_hz'], timeout_s)[0])
                self._hold_s = release['hold_at_s'] = min(self._final_hold_s, RECORDER_WINDOW * self._dt_s)
            self.set_parameters(STAGE, release, timeout_s)
            if progress:
                progress('graph ready: stage released')

    def stop(self, timeout_s: float = 10.0) -> list[int | None]:
        """Stop every started process, the data sources first and the recorder last."""
        sources = [s for s in self.started if s.spec.name != RECORDER]
        order = sources[::-1] + [s for s in self.started if s.spec.name == RECORDER]
        codes = [stop_process(s.process, timeout_s=timeout_s) for s in order]
        self.started = []
        self._close_probe()
        return codes

    def _started(self, name: str) -> Started:
        found = next((s for s in self.started if s.spec.name == name), None)
        if found is None:
            msg = f'no node {name!r} is running (started: {", ".join(s.spec.name for s in self.started)})'
            raise SupervisorError(msg)
        return found

    def kill(self, name: str, sig: int = signal.SIGKILL) -> int | None:
        """Send node ``name`` the signal ``sig`` (a fault on purpose) and stop watching it: it is
        expected down until :meth:`restart`. Its exit status."""
        started = self._started(name)
        self.started.remove(started)
        self._down[name] = started
        os.killpg(started.process.pid, sig)
        try:
            return started.process.wait(timeout=10.0)
        except subprocess.TimeoutExpired:
            return stop_process(started.process, timeout_s=5.0)

    def restart(self, name: str, timeout_s: float = 10.0) -> None:
        """Start node ``name`` again with the same arguments: after :meth:`kill`, or stopping
        the running one first."""
        old = self._down.pop(name, None)
        if old is None:
            old = self._started(name)
            stop_process(old.process, timeout_s=timeout_s)
            self.started.remove(old)
        self._launch(old.spec)

    def _launch(self, spec: LaunchNode) -> None:
        self.log_dir.mkdir(parents=True, exist_ok=True)
        log_path = self.log_dir / f'{spec.name}.log'
        with open(log_path, 'wb') as log:
            args = self._composition_args if spec is self._composition else spec.ros_arguments()
            process = subprocess.Popen(
                [str(executable_path(spec, self._bin_dir)), *args],
                stdout=log,
                stderr=subprocess.STDOUT,
                stdin=subprocess.DEVNULL,
                start_new_session=True,
                env=self.env,
            )
        if spec.name == RECORDER and self.mode == 'realtime':
            # Real time: on a busy machine the loop wins the CPU, and the recorder catches up from
            # its queues (deep enough for a second). Not in lockstep: there the loop is CPU-bound
            # and never waits, so a niced recorder would starve and its queues overflow.
            os.setpriority(os.PRIO_PROCESS, process.pid, RECORDER_NICENESS)
        self.started.append(Started(spec, process, log_path))

    # -- the probe: the supervisor's own view of the graph ---------------------------------------

    def _open_probe(self) -> None:
        if self._context is not None:
            return
        self._context = Context()
        rclpy.init(context=self._context, domain_id=self.domain_id, signal_handler_options=SignalHandlerOptions.NO)
        self._probe = Node(SUPERVISOR_NODE_NAME, context=self._context, start_parameter_services=False)
        self._executor = SingleThreadedExecutor(context=self._context)
        self._executor.add_node(self._probe)

    def _close_probe(self) -> None:
        if self._context is None:
            return
        assert self._executor is not None and self._probe is not None
        self._executor.remove_node(self._probe)
        self._probe.destroy_node()
        self._executor.shutdown()
        rclpy.try_shutdown(context=self._context)
        self._context = self._executor = self._probe = None
        self._triggers = {}
        self._parameter_clients = {}

    @property
    def probe(self) -> Node:
        if self._probe is None:
            self._open_probe()
        assert self._probe is not None
        return self._probe

    def spin_for(self, seconds: float) -> None:
        deadline = time.monotonic() + seconds
        while time.monotonic() < deadline:
            self._spin_once()

    def _spin_once(self) -> None:
        assert self._executor is not None
        self._executor.spin_once(timeout_sec=0.01)

    def check_alive(self) -> None:
        """SupervisorError with the log's tail if a started process has exited."""
        for started in self.started:
            code = started.process.poll()
            if code is not None:
                msg = (
                    f'{started.spec.name} exited with status {code}; the end of {started.log_path}:\n'
                    f'{started.log_tail()}'
                )
                raise SupervisorError(msg)

    def wait_until(self, predicate: Callable[[], bool], timeout_s: float, what: str) -> None:
        deadline = time.monotonic() + timeout_s
        while not predicate():
            self.check_alive()
            if time.monotonic() > deadline:
                msg = f'gave up after {timeout_s:g} s waiting for {what} (logs in {self.log_dir})'
                raise SupervisorError(msg)
            self._spin_once()

    def _in_graph(self, name: str) -> bool:
        return any(n == name for n, _ in self.probe.get_node_names_and_namespaces())

    def _call(self, future: Any, timeout_s: float, what: str) -> Any:
        self.wait_until(future.done, timeout_s, what)
        return future.result()

    def trigger(self, service: str, timeout_s: float = 10.0) -> tuple[bool, str]:
        """Call the std_srvs/Trigger ``service`` (``/outer_force_controller/reset``, ...)."""
        client = self._triggers.get(service)
        if client is None:
            client = self._triggers[service] = self.probe.create_client(Trigger, service)
        self.wait_until(client.service_is_ready, timeout_s, service)
        response = self._call(client.call_async(Trigger.Request()), timeout_s, f'{service} to answer')
        return bool(response.success), str(response.message)

    def recorder_status(self, timeout_s: float = 10.0) -> dict[str, Any]:
        """The recorder's ``~/status``: bag path, messages per topic, matched publishers."""
        status: dict[str, Any] = yaml.safe_load(self.trigger(f'/{RECORDER}/status', timeout_s)[1])
        return status

    def _recorder_matched(self) -> bool:
        status = self.recorder_status()
        publishers = {t: len(self.probe.get_publishers_info_by_topic(t)) for t in status['matched_publishers']}
        if unmatched_topics(status, publishers):
            self.spin_for(0.1)
            return False
        return True

    def wait_for_messages(
        self,
        topic: str,
        count: int,
        timeout_s: float,
        progress: Callable[[int], None] | None = None,
        poll_s: float = 0.25,
    ) -> None:
        """Wait until the recorder has written ``count`` messages of ``topic``."""
        deadline = time.monotonic() + timeout_s
        while True:
            status = self.recorder_status()
            if status.get('error'):
                msg = f'the recorder stopped recording: {status["error"]}'
                raise SupervisorError(msg)
            written = int(status['messages'].get(topic, 0))
            if self._paced:
                poll_s = min(poll_s, 0.25 * RECORDER_WINDOW * self._dt_s)
                paced = self._pace(status)
                if paced is not None:  # ... and every message of those samples: the source may stop next
                    written = min(written, paced)
            if progress:
                progress(written)
            if written >= count:
                return
            if time.monotonic() > deadline:
                msg = (
                    f'gave up after {timeout_s:g} s: the recorder has {written} of {count} messages '
                    f'on {topic} (logs in {self.log_dir})'
                )
                raise SupervisorError(msg)
            self.check_alive()
            self.spin_for(poll_s)

    def _pace(self, status: dict[str, Any]) -> int | None:
        """Move the stage's hold to RECORDER_WINDOW samples past what the recorder has written;
        the samples it has written every message of (None: it records none of PACED_TOPICS)."""
        matched = status['matched_publishers']
        written = min((int(status['messages'].get(t, 0)) for t in PACED_TOPICS if t in matched), default=None)
        hold = next_hold_s(written, self._hold_s, self._final_hold_s, self._dt_s)
        if hold is not None:
            self.set_parameters(STAGE, {'hold_at_s': hold})
            self._hold_s = hold
        return written

    def _parameter_client(self, node: str, timeout_s: float) -> AsyncParameterClient:
        """One client per node for the probe's life (a new one per call leaked six clients a call)."""
        client = self._parameter_clients.get(node)
        if client is None:
            client = self._parameter_clients[node] = AsyncParameterClient(self.probe, node)
        self.wait_until(client.services_are_ready, timeout_s, f'{node} parameter services')
        return client

    def get_parameters(self, node: str, names: Sequence[str], timeout_s: float = 10.0) -> list[Any]:
        client = self._parameter_client(node, timeout_s)
        result = self._call(client.get_parameters(list(names)), timeout_s, f'{node} parameters {", ".join(names)}')
        return [parameter_value_to_python(v) for v in result.values]

    def set_parameters(self, node: str, values: Mapping[str, Any], timeout_s: float = 10.0) -> None:
        client = self._parameter_client(node, timeout_s)
        result = self._call(
            client.set_parameters([Parameter(k, value=v) for k, v in values.items()]),
            timeout_s,
            f'{node} to set {", ".join(values)}',
        )
        refused = [r.reason for r in result.results if not r.successful]
        if refused:
            msg = f'{node} refused {dict(values)}: {"; ".join(refused)}'
            raise SupervisorError(msg)


@contextmanager
def stop_on_sigterm() -> Iterator[None]:
    """Turn SIGTERM into KeyboardInterrupt for the duration, so a terminated tool stops its graph."""

    def interrupt(signum: int, frame: object) -> None:
        raise KeyboardInterrupt

    previous = signal.signal(signal.SIGTERM, interrupt)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)
