"""The ``sim_stage`` node: the simulated axis and its force sensor at 1 kHz.

Publishes ``force_torque_sensor_broadcaster/wrench`` (WrenchStamped, force along the axis in
``wrench.force.z``, stamped with the sample time) and ``joint_states`` every sample, and takes
``velocity_controller/commands`` (Float64MultiArray, one element, m/s).

``mode: realtime``: a pacing thread ticks at ``rate_hz`` on absolute deadlines, and sample n
is stamped with the wall-clock time of tick 0 plus n dt: the time it is taken. At each tick
the plant advances exactly dt under the newest command, and a command that has not arrived
for the previous sample by then is counted late (it is applied at the next tick). With no
command for ``command_timeout_ms`` the servo is commanded to rest.

``mode: lockstep``: publishes /clock and sample n, then advances only when the command that
echoes sample n's stamp has arrived (see force_control.protocol), so runs are deterministic and
as fast as the controller answers. A controller that stops answering is reported on
/diagnostics after ``lockstep_timeout_s``; with no controller at all the stage free-runs at
``rate_hz`` with zero commands. While ``paused`` is true the stage holds before publishing
the next sample: start paused, let every observer (a recorder) match, then set it false, and
the bag holds the run from sample 0. ``hold_at_s`` holds the same way at a sample time: a run
of exactly ``hold_at_s / dt`` samples.

Per second on /diagnostics: ticks, late/missing commands, command latency p50/p99/max,
tick jitter p99.
"""

from __future__ import annotations

import math
import sys
import threading
import time
from collections.abc import Sequence
from typing import Any

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import WrenchStamped
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from force_control import protocol
from force_control.paramspec import Values
from force_control.ros.diagnostics import IgnoredInput, make_diagnostics
from force_control.ros.loop import run_node
from force_control.ros.parameters import ParameterGuard, declare
from force_control.ros.scheduling import apply_scheduling
from force_control.ros.wire import ClockEncoder, JointStateEncoder, WireError, WrenchEncoder, decode_float64_array
from sim_stage.models.stage import LoopStats, Sample, Stage
from sim_stage.params import NODE_NAME, STAGE_PARAMS, StageConfig, stage_config

DATA_QOS = QoSProfile(depth=protocol.DATA_HISTORY_DEPTH, reliability=ReliabilityPolicy.RELIABLE)


class StageNode(Node):
    """The stage node; ``close()`` stops its pacing thread."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(NODE_NAME, **kwargs)
        values = declare(self, STAGE_PARAMS)
        v = Values(values)
        self._mode = v.text('mode')
        self._frame_id = v.text('frame_id')
        self._joint_name = v.text('joint_name')
        self._command_timeout_ns = round(v.number('command_timeout_ms') * 1e6)
        self._lockstep_timeout_s = v.number('lockstep_timeout_s')
        self._wait_for_controller_s = v.number('wait_for_controller_s')
        config = stage_config(values)
        scheduling = apply_scheduling(v.integer('sched_priority'), v.integer('cpu_affinity'))
        self._lock = threading.Lock()
        self._stage = Stage(config)  # real time restamps it at the first tick
        warm = Stage(config)  # load the compiled kernels now, not on the first tick
        warm.sample()
        warm.advance(0.0)
        self._guard = ParameterGuard(self, STAGE_PARAMS, values, stage_config, self._reconfigure)

        self._wrench_wire = WrenchEncoder(self._frame_id)
        self._joint_wire = JointStateEncoder(self._joint_name)
        self._clock_wire = ClockEncoder()
        self._wrench_pub = self.create_publisher(WrenchStamped, protocol.WRENCH_TOPIC, DATA_QOS)
        self._joint_pub = self.create_publisher(JointState, protocol.JOINT_STATES_TOPIC, DATA_QOS)
        self._diag_pub = self.create_publisher(DiagnosticArray, protocol.DIAGNOSTICS_TOPIC, 10)
        self._clock_pub = (
            self.create_publisher(Clock, protocol.CLOCK_TOPIC, DATA_QOS) if self._mode == 'lockstep' else None
        )
        self._command_sub = self.create_subscription(  # raw: decoded by force_control.ros.wire
            Float64MultiArray, protocol.COMMAND_TOPIC, self._on_command, DATA_QOS, raw=True
        )

        self._stats = LoopStats()
        self._published_mono_ns: dict[int, int] = {}
        self._latest_command = 0.0
        self._latest_echo: int | None = None
        self._latest_arrival_ns = 0
        self._unlabelled_warned = False
        self._ignored = IgnoredInput(self)
        self._current_published = False
        self._current_answerable = False
        # Lockstep state: the sample awaiting its command, and how the stage is being driven.
        self._awaiting: Sample | None = None
        self._awaiting_since = 0.0
        self._stall_reported = False
        self._free_running = False
        self._gone_since: float | None = None
        self._started_mono = time.monotonic()
        self._paused = v.flag('paused')
        self._hold_at_ns = round(v.number('hold_at_s') * 1e9)
        self._held = False  # lockstep: the next sample is due but held (paused or hold_at_s)
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None

        self.create_timer(1.0, self._publish_diagnostics)
        if self._mode == 'realtime':
            # The pacing thread and the executor share the GIL: hand it over every 0.1 ms, not
            # every 5 ms (Python's default), or a busy executor delays ticks by whole milliseconds.
            sys.setswitchinterval(1e-4)
            self._thread = threading.Thread(target=self._pace, name='sim_stage_pacing', daemon=True)
            self._thread.start()
        else:
            self.create_timer(0.05, self._watch_lockstep)
            self._free_timer = self.create_timer(config.dt_s, self._free_run_tick)
            self._free_timer.cancel()
        self.get_logger().info(
            f'{self._mode} at {1.0 / config.dt_s:g} Hz, {config.plant.inner_loop} servo, '
            f'k = {config.plant.stiffness_n_per_m:g} N/m' + (f'; {scheduling}' if scheduling else '')
        )

    # -- parameters ---------------------------------------------------------------------------

    def _reconfigure(self, config: StageConfig, changed: set[str]) -> None:
        with self._lock:
            self._stage.reconfigure(config)
            values = self._guard.values
            self._hold_at_ns = round(float(values['hold_at_s']) * 1e9)  # type: ignore[arg-type]
            paused = bool(values['paused'])
            if paused != self._paused:
                self._paused = paused
                self._started_mono = time.monotonic()  # wait_for_controller_s counts from here
            if self._held and not self._paused:
                self._held = False
                self._emit_lockstep()

    # -- publishing ---------------------------------------------------------------------------

    def _publish(self, sample: Sample) -> None:
        # Pre-laid-out CDR published raw (force_control.ros.wire): rclpy's per-message conversion was
        # most of a tick's time.
        # Joint state before wrench: once the controller can see sample n, all of it is out.
        self._joint_pub.publish(
            self._joint_wire.encode(sample.stamp_ns, sample.position_m, sample.velocity_m_per_s, sample.effort_n)
        )
        if not sample.dropped:
            wrench = self._wrench_wire.encode(sample.stamp_ns, sample.reading_n)
            self._published_mono_ns[sample.index] = time.monotonic_ns()
            if len(self._published_mono_ns) > 4096:
                self._published_mono_ns.pop(next(iter(self._published_mono_ns)))
            self._wrench_pub.publish(wrench)
        # /clock last: the controller wakes for the wrench and answers while the clock follows
        # (its stale check takes the newer of clock and stamp). Measured in lockstep, 5 s runs
        # interleaved: 1.55x real time against 1.43x with the clock first (median of 3 each).
        if self._clock_pub is not None:
            self._clock_pub.publish(self._clock_wire.encode(sample.stamp_ns))

    # -- commands -----------------------------------------------------------------------------

    def _on_command(self, data: bytes) -> None:
        arrival = time.monotonic_ns()
        try:
            msg = decode_float64_array(data)
        except WireError as exc:
            self._ignored.warn('malformed', f'ignored a velocity command: {exc}')
            return
        if len(msg.values) != 1:
            self._ignored.warn(
                'size',
                f'ignored a velocity command with {len(msg.values)} elements '
                f'{list(msg.values)[:3]}: expected one (m/s)',
            )
            return
        if not math.isfinite(msg.values[0]):
            self._ignored.warn(
                'non-finite', f'ignored a velocity command of {msg.values[0]} m/s: expected a finite value'
            )
            return
        label = msg.labels[0] if msg.labels else ''
        echo = protocol.parse_sample_echo(label)
        if echo is None and label:
            # A labelled command that answers no sample (the controller's safe-stop zero): it
            # sets what the servo holds but is not the answer lockstep waits for.
            with self._lock:
                self._latest_command = msg.values[0]
                if self._mode == 'realtime':
                    self._latest_arrival_ns = arrival
            return
        if echo is None and not self._unlabelled_warned:
            self._unlabelled_warned = True
            self.get_logger().warn(
                'velocity commands carry no sample echo: lockstep takes each as the answer to the '
                'current sample and real time cannot measure latency'
            )
        with self._lock:
            index = None if echo is None else self._stage.index_of(echo)
            if index is not None and index in self._published_mono_ns:
                self._stats.latency(arrival - self._published_mono_ns[index])
            if self._mode == 'realtime':
                self._latest_command = msg.values[0]
                self._latest_echo = index
                self._latest_arrival_ns = arrival
                return
            awaiting = self._awaiting
            if awaiting is None or (index is not None and index != awaiting.index):
                self._stats.stale += 1
                self._ignored.warn(
                    'stale',
                    f'ignored a velocity command for sample {index}: '
                    + ('none is awaited' if awaiting is None else f'awaiting {awaiting.index}'),
                )
                return
            self._awaiting = None
            self._latest_command = msg.values[0]
            self._advance(self._latest_command)
            self._emit_lockstep()

    # -- stepping (callers hold the lock) -------------------------------------------------------

    def _advance(self, command: float) -> None:
        self._stage.advance(command)
        self._current_published = False

    def _publish_current(self) -> Sample:
        """Sample and publish the current state, once per index."""
        sample = self._stage.sample()
        self._publish(sample)
        self._current_published = True
        self._current_answerable = not sample.dropped and not self._unlabelled_warned
        self._stats.ticks += 1
        return sample

    # -- lockstep -----------------------------------------------------------------------------

    def _controller_in_graph(self) -> bool:
        """Some node both publishes commands and reads the wrench (graph discovery only)."""
        commanders = {
            (i.node_namespace, i.node_name) for i in self.get_publishers_info_by_topic(self._command_sub.topic_name)
        }
        listening = {
            (i.node_namespace, i.node_name) for i in self.get_subscriptions_info_by_topic(self._wrench_pub.topic_name)
        }
        return bool(commanders & listening)

    def _controller_ready(self) -> bool:
        """The controller is in the graph and every wrench reader is matched: safe to publish.

        Other wrench readers (a recorder, a probe) do not count as a controller: lockstep must
        not publish a sample before the controller itself can receive it.
        """
        readers = len(self.get_subscriptions_info_by_topic(self._wrench_pub.topic_name))
        return (
            self._controller_in_graph()
            and self._command_sub.get_publisher_count() > 0
            and self._wrench_pub.get_subscription_count() >= readers
        )

    def _emit_lockstep(self) -> None:
        """Publish the next sample; dropped samples advance at once under the held command.

        Paused, or at ``hold_at_s``, the sample is held instead until released.
        """
        while True:
            if self._paused or 0 < self._hold_at_ns <= self._stage.stamp_ns(self._stage.index):
                self._held = True
                return
            sample = self._publish_current()
            if not sample.dropped:
                break
            self._advance(self._latest_command)
        self._awaiting = sample
        self._awaiting_since = time.monotonic()
        self._stall_reported = False

    def _watch_lockstep(self) -> None:
        with self._lock:
            if self._paused:
                return
            if self._free_running:
                if self._controller_ready():
                    self._free_running = False
                    self._free_timer.cancel()
                    self.get_logger().info('controller found: stepping in lockstep')
                    self._advance(0.0)
                    self._emit_lockstep()
                return
            if self._awaiting is None and self._stage.index == 0:
                if self._controller_ready():
                    self.get_logger().info('controller found: stepping in lockstep')
                    self._emit_lockstep()
                elif time.monotonic() - self._started_mono >= self._wait_for_controller_s:
                    self._start_free_run('no controller')
                return
            if self._awaiting is None:
                return
            waited = time.monotonic() - self._awaiting_since
            # Gone only if no commanding reader is left for a whole timeout: readers joining or
            # leaving (a recorder, `ros2 topic echo`) must not break a deterministic run.
            if self._controller_in_graph():
                self._gone_since = None
            elif self._gone_since is None:
                self._gone_since = time.monotonic()
            if self._gone_since is not None and time.monotonic() - self._gone_since >= self._lockstep_timeout_s:
                self._awaiting = None
                self._gone_since = None
                self._start_free_run('the controller is gone')
            elif waited >= self._lockstep_timeout_s and not self._stall_reported:
                self._stall_reported = True
                self.get_logger().warn(
                    f'stalled: no command for sample {self._awaiting.index} '
                    f'(t = {self._awaiting.stamp_ns / 1e9:.3f} s) after {waited:.1f} s'
                )

    def _start_free_run(self, why: str) -> None:
        self._free_running = True
        self._latest_command = 0.0
        self.get_logger().info(f'{why}: free-running at rate with zero commands')
        self._free_timer.reset()

    def _free_run_tick(self) -> None:
        with self._lock:
            if not self._free_running or self._paused:
                return
            if self._current_published:
                self._advance(0.0)
            self._publish_current()

    # -- real time ----------------------------------------------------------------------------

    def _pace(self) -> None:
        """Tick on absolute deadlines: the plant always advances exactly dt per tick."""
        try:
            self._pace_until_stopped()
        except Exception:  # a shutdown may race the last publish; anything else is a bug
            if self.context.ok() and not self._stop.is_set():
                raise

    def _pace_until_stopped(self) -> None:
        period = self._stage.dt_ns
        with self._lock:
            # The ticks follow absolute deadlines from here: sample n is taken at the wall-clock
            # time of tick 0 plus n dt, and stamped so.
            self._stage.restamp(self.get_clock().now().nanoseconds)
            deadline = time.monotonic_ns() + period
            self._publish_current()
        while not self._stop.is_set():
            delay = deadline - time.monotonic_ns()
            if delay > 0:
                time.sleep(delay / 1e9)
            now = time.monotonic_ns()
            attached = self._command_sub.get_publisher_count() > 0
            with self._lock:
                self._stats.jitters_ns.append(now - deadline)
                command = self._latest_command
                if attached and self._current_answerable and self._latest_echo != self._stage.index:
                    self._stats.late += 1  # the answer to the last sample has not arrived
                if now - self._latest_arrival_ns > self._command_timeout_ns:
                    command = 0.0  # no controller, or one that stopped: bring the servo to rest
                    if attached:
                        self._stats.missing += 1
                self._advance(command)
                self._publish_current()
            deadline += period

    # -- diagnostics --------------------------------------------------------------------------

    def _publish_diagnostics(self) -> None:
        with self._lock:
            stats, self._stats = self._stats, LoopStats()
            index = self._stage.index
            stalled = self._stall_reported
            free = self._free_running
            paused = self._paused
            held = self._held
        figures = stats.summary()
        level = DiagnosticStatus.OK
        message = f'{self._mode}: {figures["ticks"]} ticks'
        if stalled:
            level, message = DiagnosticStatus.WARN, 'stalled: waiting for the controller'
        elif paused:
            message += ', paused'
        elif held:
            message += f', holding at t = {self._stage.stamp_ns(index) / 1e9:g} s (hold_at_s)'
        elif free:
            message += ', free-running (no controller)'
        elif figures['late_commands'] or figures['missing_commands']:
            level = DiagnosticStatus.WARN
            message += f', {figures["late_commands"]} late commands'
        values = {
            **figures,
            'sample': index,
            'sim_time_s': self._stage.stamp_ns(index) / 1e9,
            'mode': self._mode,
            'paused': paused,
            'held': held,
            'ignored_messages': self._ignored.count,
        }
        self._diag_pub.publish(make_diagnostics(self, 'sim_stage: loop', level, message, values))

    def close(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=2.0)


def main(args: Sequence[str] | None = None) -> None:
    run_node(StageNode, NODE_NAME, args)


if __name__ == '__main__':
    main()
