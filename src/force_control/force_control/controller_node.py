"""The ``outer_force_controller`` node: SPR/TTC/TTCA around a velocity-controlled axis.

Event-driven: every ``force_torque_sensor_broadcaster/wrench`` sample (force along the axis in
``wrench.force.z``) runs one law step and publishes the velocity command on
``velocity_controller/commands`` (the ros2_control JointGroupVelocityController's topic),
then one state message on ``~/state`` (fields in force_control.protocol.STATE_FIELDS). When it
falls behind in real time, every waiting sample is safety-checked but only the newest runs the
law (the others are counted as ``skipped_samples`` on /diagnostics); in real time the wrench
is read best effort, under sim time reliably. The
reference runs on the samples' stamps: t = stamp - stamp of the first sample after start,
reset or a reference change, so the node is as deterministic as its input.

Bad input changes nothing and says why in the log (throttled): bytes that are not a
WrenchStamped, a wrench in a frame other than ``sensor_frame_id``, a repeated stamp. A sample
stamped before the last one is not controlled but answered with the command already held; a
second one that follows it, more than ``sensor_timeout_ms`` back, is a new time base (a
restarted lockstep stage, a looped bag) and restarts the law and the reference. Every reading
is safety-checked whatever its stamp.

Every parameter of ``force_control.params.CONTROLLER_PARAMS`` is declared with its range;
``controller``, the gains and ``reference.*`` may change while running (bumpless: the
feed-forward blends over ``blend_time_s``); an invalid set is rejected with a reason and
changes nothing.

Safety: a stale force (none within ``sensor_timeout_ms``), a non-finite reading, a reading at
the sensor range or above ``force_limit_n`` latches a safe stop: zero velocity from then on,
the reason on /diagnostics and in the log, until ``~/reset`` (std_srvs/Trigger). A reset while
the force is still over the limit retracts the axis at ``retract_speed_m_per_s`` until the force
is inside the limits, then control resumes (``stop`` holds the reason meanwhile, ``flags`` has
FLAG_RETRACTING). The stale watch arms on the first sample. ``~/tare``
zeroes the sensor bias from the last ``tare_samples`` readings, out of contact only.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Mapping, Sequence
from typing import Any

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import WrenchStamped
from rclpy.clock import ROSClock
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from std_msgs.msg import Float64MultiArray
from std_srvs.srv import Trigger

from force_control import protocol
from force_control.diagnostics import IgnoredInput, make_diagnostics
from force_control.errors import ForceControlError
from force_control.laws import CONTROLLERS, ForceLaw
from force_control.params import CONTROLLER_PARAMS, NODE_NAME, ControllerConfig, controller_config
from force_control.paramspec import Values
from force_control.reference import Reference
from force_control.ros_main import run_node
from force_control.ros_params import ParameterGuard, declare
from force_control.scheduling import apply_scheduling
from force_control.wire import Float64ArrayEncoder, WireError, decode_wrench, encode_float64_array

DATA_QOS = QoSProfile(depth=protocol.DATA_HISTORY_DEPTH, reliability=ReliabilityPolicy.RELIABLE)
STOP_STALE, STOP_NON_FINITE, STOP_OVER_RANGE, STOP_OVER_FORCE = 1, 2, 3, 4
SAFE_STOP_COMMAND = encode_float64_array('safe_stop', [0.0])


class OuterForceController(Node):
    """The controller node."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(NODE_NAME, **kwargs)
        values = declare(self, CONTROLLER_PARAMS)
        self._config = controller_config(values)
        v = Values(values)
        scheduling = apply_scheduling(v.integer('sched_priority'), v.integer('cpu_affinity'))
        self._period_s = 1.0 / v.number('sample_rate_hz')
        self._force_limit = v.number('force_limit_n')
        self._sensor_range = v.number('sensor_range_n')
        self._timeout_ns = round(v.number('sensor_timeout_ms') * 1e6)
        self._retract_speed = v.number('retract_speed_m_per_s')
        self._retract_timeout_ns = round(v.number('retract_timeout_s') * 1e9)
        self._frame_id = v.text('sensor_frame_id')
        self._ignored = IgnoredInput(self)
        self._tare_window: deque[float] = deque(maxlen=v.integer('tare_samples'))
        self._law = ForceLaw(self._config.law)
        self._reference = Reference(self._config.reference, self._period_s, self._config.feedforward)
        # Load the compiled kernels now, not on the first sample (a cold start takes ~1 s).
        ForceLaw(self._config.law).step(0.0, 0.0, 0.0, self._period_s)
        self._reference.sample(0.0)
        self._guard = ParameterGuard(
            self, CONTROLLER_PARAMS, values, controller_config, self._apply, errors=(ForceControlError,)
        )

        # The subscription first: a lockstep stage starts once it sees the command publisher.
        # Raw: the wrench is read from its CDR bytes and commands and state are written as CDR
        # (force_control.wire), a fifth of rclpy's conversion time. Under sim time (lockstep, a
        # replayed bag) every sample must be answered: reliable. In real time only the newest
        # matters, and a reliable reader that lost samples (its process stalled, its socket
        # overflowed) would hold every newer one back until the repair: best effort.
        sim_time = bool(self.get_parameter('use_sim_time').value)
        wrench_qos = QoSProfile(
            depth=protocol.DATA_HISTORY_DEPTH,
            reliability=(ReliabilityPolicy.RELIABLE if sim_time else ReliabilityPolicy.BEST_EFFORT),
        )
        self._wrench_sub = self.create_subscription(
            WrenchStamped, protocol.WRENCH_TOPIC, self._on_wrench, wrench_qos, raw=True
        )
        self._state_wire = Float64ArrayEncoder(protocol.STATE_LABEL, len(protocol.STATE_FIELDS))
        self._command_pub = self.create_publisher(Float64MultiArray, protocol.COMMAND_TOPIC, DATA_QOS)
        self._state_pub = self.create_publisher(Float64MultiArray, protocol.CONTROLLER_STATE_TOPIC, DATA_QOS)
        self._diag_pub = self.create_publisher(DiagnosticArray, protocol.DIAGNOSTICS_TOPIC, 10)
        self.create_service(Trigger, '~/reset', self._on_reset)
        self.create_service(Trigger, '~/tare', self._on_tare)
        self._watch_period_ns = max(self._timeout_ns // 4, 1_000_000)
        self._last_watch_ns: int | None = None
        self._graced = False  # the last check was let off (see _watch_sensor)
        self.create_timer(self._watch_period_ns / 1e9, self._watch_sensor)
        self.create_timer(1.0, self._publish_diagnostics)

        self._origin_ns: int | None = None  # reference time origin (a sample stamp)
        self._last_stamp_ns: int | None = None
        self._back_stamp_ns: int | None = None  # an ignored sample stamped before the last one
        self._last_command = 0.0
        self._last_sample_clock_ns: int | None = None  # node clock when the last sample came
        self._bias_n = 0.0
        self._stop = 0
        self._stop_detail = ''
        # Recovery from an over-force/over-range stop: the stamp the retraction began at, or None.
        self._retract_since_ns: int | None = None
        self._last_reading_n = math.nan
        self._samples = 0
        self._skipped = 0  # samples taken behind a newer one (real time, after a stall)
        self._last_error_n = math.nan
        self.get_logger().info(
            f'{self._config.law.controller} k_f = {self._config.law.k_f:g}, reference '
            f'{self._config.reference.type}; waiting for {protocol.WRENCH_TOPIC}'
            + (f'; {scheduling}' if scheduling else '')
        )

    # -- parameters ---------------------------------------------------------------------------

    def _apply(self, config: ControllerConfig, changed: set[str]) -> None:
        self._law.set_params(config.law)
        if config.reference != self._config.reference or config.feedforward != self._config.feedforward:
            self._reference = Reference(config.reference, self._period_s, config.feedforward)
            self._origin_ns = None  # the new trajectory starts at the next sample
            self._law.restart_blend()
        self._config = config

    # -- the control cycle --------------------------------------------------------------------

    def _take_wrench(self) -> bytes | None:
        with self._wrench_sub.handle:
            taken = self._wrench_sub.handle.take_message(WrenchStamped, True)
        return None if taken is None else bytes(taken[0])

    def _decode(self, data: bytes) -> tuple[int, float] | None:
        """A wrench sample's stamp and axial force, or None (logged) if it is not one."""
        try:
            wrench = decode_wrench(data)
        except WireError as exc:
            self._ignored.warn('malformed', f'ignored a wrench: {exc}')
            return None
        if self._frame_id and wrench.frame_id != self._frame_id:
            self._ignored.warn(
                'frame', f'ignored a wrench in frame {wrench.frame_id!r}: expected {self._frame_id!r} (sensor_frame_id)'
            )
            return None
        return wrench.stamp_ns, wrench.force[2]

    def _on_wrench(self, data: bytes) -> None:
        # Behind (the process was descheduled): every waiting reading is safety-checked, but
        # only the newest is controlled - a command for an old sample would only come later.
        # A repeated or out-of-order sample behind a newer one is served after it, as bad input.
        sample = self._decode(data)
        behind: list[tuple[int, float]] = []
        while (newer := self._take_wrench()) is not None:
            following = self._decode(newer)
            if following is None:
                continue
            if sample is not None and following[0] <= sample[0]:
                behind.append(following)
                continue
            if sample is not None:
                self._samples += 1
                self._skipped += 1
                self._check_reading(sample[1])
            sample = following
        if sample is not None:
            self._serve(*sample)
        for late in behind:
            self._serve(*late)

    def _serve(self, stamp: int, reading: float) -> None:
        # Every reading is the sensor's, whatever its stamp says: a non-finite or over-limit one
        # latches the stop even when its stamp keeps it from being controlled (a faulty driver
        # beside the real one, a restarted sensor).
        self._check_reading(reading)
        # A repeated or older stamp is no sign of a live sensor: it leaves the staleness watch as it is.
        if self._last_stamp_ns is not None and stamp == self._last_stamp_ns:
            self._ignored.warn('repeated', f'ignored a repeated wrench stamped {stamp} ns')
            return
        if self._last_stamp_ns is not None and stamp < self._last_stamp_ns:
            back, self._back_stamp_ns = self._back_stamp_ns, stamp
            # A new time base jumps back by far more than the sensor timeout; a few milliseconds
            # back is one odd sample ahead of the rest (another publisher stamping with its clock).
            if back is None or stamp <= back or self._last_stamp_ns - stamp <= self._timeout_ns:
                # One sample out of order: not controlled, and answered with the command the
                # servo already holds (a lockstep stage waits for an answer to every sample).
                self._ignored.warn(
                    'back',
                    f'ignored a wrench stamped {stamp} ns, before the last one '
                    f'({self._last_stamp_ns} ns); holding the last command',
                )
                self._command_pub.publish(encode_float64_array(protocol.sample_echo(stamp), [self._last_command]))
                return
            # Two in a row that follow each other, far back: a new time base (a restarted
            # lockstep stage, a looped bag), so start afresh rather than stall.
            self.get_logger().warn(
                f'wrench stamps went back from {self._last_stamp_ns} to {stamp} ns: '
                'restarting the law and the reference'
            )
            self._law.reset()
            self._origin_ns = None
            self._last_stamp_ns = None
        self._back_stamp_ns = None
        self._samples += 1
        clock = self.get_clock()
        # Under sim time the stamps are that clock, and /clock (best effort) can lag the samples:
        # judge staleness against the newer of the two.
        now_ns = clock.now().nanoseconds
        sim_time = isinstance(clock, ROSClock) and clock.ros_time_is_active
        self._last_sample_clock_ns = max(now_ns, stamp) if sim_time else now_ns
        since = self._period_s if self._last_stamp_ns is None else (stamp - self._last_stamp_ns) / 1e9
        self._last_stamp_ns = stamp
        self._last_reading_n = reading
        if math.isfinite(reading) and not self._law.in_contact:
            self._tare_window.append(reading)
        if self._origin_ns is None:
            self._origin_ns = stamp
        t = (stamp - self._origin_ns) / 1e9
        desired, rate = self._reference.sample(t)
        force = reading - self._bias_n
        if self._retract_since_ns is not None:
            command = self._retract(stamp, reading)
        elif self._stop:
            command = 0.0
        else:
            command = self._law.step(force, desired, rate, since)
            self._last_error_n = force - desired
        self._publish(stamp, t, desired, rate, force, command)

    def _over_limit(self, reading: float) -> tuple[int, str] | None:
        """The stop a finite reading calls for (over-range, over-force), or None."""
        if abs(reading) >= self._sensor_range * (1.0 - 1e-4):
            return STOP_OVER_RANGE, f'reading {reading:.6g} N, range +-{self._sensor_range:g} N'
        if abs(reading - self._bias_n) > self._force_limit:
            force = abs(reading - self._bias_n)
            return STOP_OVER_FORCE, f'|f| = {force:.6g} N > force_limit_n = {self._force_limit:g} N'
        return None

    @property
    def _latched(self) -> bool:
        """Stopped, and not retracting: zero velocity until ~/reset."""
        return bool(self._stop) and self._retract_since_ns is None

    def _check_reading(self, reading: float) -> None:
        if self._latched:
            return
        if not math.isfinite(reading):
            self._latch(STOP_NON_FINITE, f'reading {reading}')
            return
        over = self._over_limit(reading)
        if over is not None and self._retract_since_ns is None:
            self._latch(*over)  # while retracting, an over-limit reading is what is being left

    def _retract(self, stamp: int, reading: float) -> float:
        """The command of one sample of the retraction after a reset from over-force/over-range.

        Away from the surface (the law's own convention: a positive xd_dot presses harder) at
        ``retract_speed_m_per_s`` until the reading is inside the limits; then zero for this
        sample, and the law and the reference start afresh at the next. Still over the limit
        after ``retract_timeout_s``: the stop latches again.
        """
        assert self._retract_since_ns is not None
        over = self._over_limit(reading)
        if over is None:
            self._retract_since_ns = None
            self._stop = 0
            self._stop_detail = ''
            self._law.reset()
            self._origin_ns = None
            self.get_logger().info(f'retracted: reading {reading:.6g} N is inside the limits; control resumes')
            return 0.0
        if stamp - self._retract_since_ns > self._retract_timeout_ns:
            self._retract_since_ns = None
            self._stop = 0
            self._latch(
                over[0],
                f'{over[1]}, still after retracting for {self._retract_timeout_ns / 1e9:g} s (retract_timeout_s)',
            )
            return 0.0
        return -self._retract_speed

    def _publish(self, stamp: int, t: float, desired: float, rate: float, force: float, command: float) -> None:
        self._last_command = command
        self._command_pub.publish(encode_float64_array(protocol.sample_echo(stamp), [command]))
        law = self._law
        self._state_pub.publish(
            self._state_wire.encode(
                (
                    stamp / 1e9,
                    t,
                    desired,
                    rate,
                    force,
                    force - desired,
                    command,
                    law.gamma_hat,
                    float(CONTROLLERS.index(law.params.controller)),
                    float(law.flags | (protocol.FLAG_RETRACTING if self._retract_since_ns is not None else 0)),
                    float(self._stop),
                )
            )
        )

    # -- safety -------------------------------------------------------------------------------

    def _latch(self, reason: int, detail: str) -> None:
        if self._latched:
            return
        self._retract_since_ns = None  # a stale or non-finite force ends a retraction too
        self._stop = reason
        self._stop_detail = detail
        self.get_logger().error(
            f'safe stop: {protocol.STOP_REASONS[reason]} ({detail}); commanding zero velocity until ~/reset'
        )
        self._publish_zero()

    def _publish_zero(self) -> None:
        self._last_command = 0.0
        self._command_pub.publish(SAFE_STOP_COMMAND)

    def _watch_sensor(self) -> None:
        now = self.get_clock().now().nanoseconds
        # A sample waiting now is a live sensor, whatever serving it costs: the check is made
        # at the time the sample was found, not after the serve (the first serve of a process
        # can take a hundred milliseconds, which once latched a stale stop at every fifth start).
        waiting = self._take_wrench()
        if waiting is not None:
            self._on_wrench(waiting)
            stalled = self._graced = False
        else:
            # This check itself late by whole periods: this process was not running (descheduled,
            # stopped). Its own DDS threads were not either, so samples may still be on their way:
            # judge at the next check, not now - once; a process that never runs on time still stops.
            late = self._last_watch_ns is not None and now - self._last_watch_ns > 2 * self._watch_period_ns
            stalled = self._graced = late and not self._graced
        self._last_watch_ns = now
        if self._latched:
            self._publish_zero()
            return
        last = self._last_sample_clock_ns
        if waiting is None and last is not None and now - last > self._timeout_ns and not stalled:
            self._latch(STOP_STALE, f'last sample {(now - last) / 1e6:.1f} ms ago')

    def _on_reset(self, request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        now = self.get_clock().now().nanoseconds
        if self._last_sample_clock_ns is not None and now - self._last_sample_clock_ns > self._timeout_ns:
            response.success = False
            response.message = 'not reset: the force is still stale (no recent sample)'
            return response
        if self._retract_since_ns is not None:
            response.success = True
            response.message = 'retracting already; control resumes once the force is inside the limits'
            return response
        if self._stop and not math.isfinite(self._last_reading_n):
            response.success = False
            response.message = f'not reset: the last reading is {self._last_reading_n} (not finite)'
            return response
        over = self._over_limit(self._last_reading_n) if self._stop else None
        if over is not None and self._last_stamp_ns is not None:
            # Still pressing too hard: a plain reset would latch again at the next sample.
            self._retract_since_ns = self._last_stamp_ns
            response.success = True
            response.message = (
                f'retracting at {self._retract_speed:g} m/s (retract_speed_m_per_s) until the '
                f'force is inside the limits ({over[1]}); control resumes then'
            )
            self.get_logger().info(response.message)
            return response
        was = protocol.STOP_REASONS.get(self._stop, 'running')
        self._stop = 0
        self._stop_detail = ''
        self._law.reset()
        self._origin_ns = None
        response.success = True
        response.message = f'reset (was: {was}); the law and the reference restart at the next sample'
        self.get_logger().info(response.message)
        return response

    def _on_tare(self, request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        if self._law.in_contact:
            response.success = False
            response.message = 'not tared: in contact; tare only off the surface'
        elif len(self._tare_window) < (self._tare_window.maxlen or 1):
            response.success = False
            response.message = (
                f'not tared: {len(self._tare_window)} readings out of contact so far, need {self._tare_window.maxlen}'
            )
        else:
            self._bias_n = sum(self._tare_window) / len(self._tare_window)
            response.success = True
            response.message = f'tared: bias {self._bias_n:.6g} N'
            self.get_logger().info(response.message)
        return response

    # -- diagnostics --------------------------------------------------------------------------

    def _publish_diagnostics(self) -> None:
        law = self._law
        if self._retract_since_ns is not None:
            level = DiagnosticStatus.WARN
            message = (
                f'retracting at {self._retract_speed:g} m/s from a safe stop: '
                f'{protocol.STOP_REASONS[self._stop]} ({self._stop_detail})'
            )
        elif self._stop:
            level = DiagnosticStatus.ERROR
            message = f'safe stop: {protocol.STOP_REASONS[self._stop]} ({self._stop_detail})'
        elif self._samples == 0:
            level, message = DiagnosticStatus.WARN, 'no force samples yet'
        else:
            level = DiagnosticStatus.OK
            message = f'{law.params.controller} {"in contact" if law.in_contact else "approaching"}'
        values: Mapping[str, object] = {
            'controller': law.params.controller,
            'k_f': law.params.k_f,
            'gamma_hat': law.gamma_hat,
            'in_contact': law.in_contact,
            'samples': self._samples,
            'skipped_samples': self._skipped,
            'ignored_messages': self._ignored.count,
            'force_error_n': self._last_error_n,
            'bias_n': self._bias_n,
            'safe_stop': self._stop,
        }
        self._diag_pub.publish(make_diagnostics(self, 'outer_force_controller', level, message, values))


def main(args: Sequence[str] | None = None) -> None:
    run_node(OuterForceController, NODE_NAME, args)


if __name__ == '__main__':
    main()
