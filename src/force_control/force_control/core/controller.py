"""The controller core: the law behind the safety watchdog, the time base, tare and reset (pure).

What ``outer_force_controller`` does with a force reading, without ROS (as control_toolbox's
``Pid`` is to ``PidROS``): the node decodes a wrench, calls :meth:`ControllerCore.sample` with
its stamp (integer ns), the axial force (N) and the node clock (ns), and publishes what comes
back - the velocity command and one row of ``force_control.protocol.STATE_FIELDS``. The
offline simulator's step-by-step loop drives this same class, and its compiled loop calls the
same ``force_control.core.safety`` kernels, so a simulated run stops where the
graph would.

Safety: a stale force (no sample within ``sensor_timeout_ns``), a non-finite reading, a reading
at the sensor range or one above ``force_limit_n`` latches a safe stop (:class:`StopReason`):
zero velocity until :meth:`reset`. A reset while the force is still over the limit retracts the
axis at ``retract_speed_m_per_s`` until the reading is inside the limits (then the law and the
reference restart); still over after ``retract_timeout_ns``, the stop latches again.

Time base (force_control.core.timebase): the reference runs on the samples' stamps; a repeated
stamp is ignored, one stamped before the last is answered with the command already held, and a
new time base restarts the law and the reference. Every reading is safety-checked whatever its
stamp: one :func:`~force_control.core.safety.reading_stop` verdict per sample serves the latch
and the retraction alike.

What the node must say or do is left in :attr:`ControllerCore.notices` (no logging here).
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field

from force_control.core.command import ArmCommand, CommandParams
from force_control.core.laws import CONTROLLERS, ForceLaw, LawParams
from force_control.core.reference import Reference, ReferenceParams
from force_control.core.safety import (
    FLAG_RETRACTING,
    SafetyLimits,
    StopReason,
    is_stale,
    reading_stop,
    reading_stop_detail,
)
from force_control.core.timebase import Arrival, TimeBase
from force_control.core.topic_reference import TopicReference, TopicReferenceParams


@dataclass(frozen=True)
class ControllerConfig:
    """The law, the reference and the feed-forward mode of one controller set-up, and its limits."""

    law: LawParams
    reference: ReferenceParams
    feedforward: str = 'secant'
    limits: SafetyLimits = field(default_factory=SafetyLimits)
    period_s: float = 1e-3  # nominal sample period: the feed-forward horizon, the first sample's interval
    command: CommandParams = field(default_factory=CommandParams)
    # The desired force from ~/desired_wrench instead of ``reference`` (reference.type topic).
    use_topic: bool = False
    topic: TopicReferenceParams = field(default_factory=TopicReferenceParams)
    # The unit vector of the sensor frame the wrench's force is projected on (read-only).
    force_axis: tuple[float, float, float] = (0.0, 0.0, 1.0)


@dataclass(frozen=True)
class Answer:
    """What one sample is answered with: the arm's command, and the state row if it was controlled.

    ``command``: in the command interface's unit (force_control.core.command): m/s for a
    velocity or a twist, m for a position.
    """

    command: float
    state: tuple[float, ...] | None


@dataclass(frozen=True)
class Notice:
    """Something the node should tell: ``level`` info, warn, ignored (throttled per ``kind``) or stop."""

    level: str
    text: str
    kind: str = ''


@dataclass(frozen=True)
class Status:
    """The core's health for /diagnostics: ``level`` ok, warn or error."""

    level: str
    message: str
    values: dict[str, object]


class ControllerCore:
    """One axis's force controller: construct, then feed it samples (see the module docstring)."""

    def __init__(self, config: ControllerConfig) -> None:
        self._config = config
        self._limits = config.limits
        self._law = ForceLaw(config.law)
        self._reference = Reference(config.reference, config.period_s, config.feedforward)
        self._arm = ArmCommand(config.command, config.period_s)
        # Always fed, so that a switch to reference.type topic finds the feed already fresh.
        self._topic = TopicReference(config.topic)
        self._last_position_m = math.nan  # the joint position of the last sample (position interface)
        self._tare_window: deque[float] = deque(maxlen=self._limits.tare_samples)
        self.notices: list[Notice] = []
        self._time_base = TimeBase(self._limits.sensor_timeout_ns, config.period_s)
        self._last_command = 0.0  # the arm's, in its interface's unit
        self._last_sample_clock_ns: int | None = None  # the clock when the last sample came
        self._bias_n = 0.0
        self._stop = StopReason.RUNNING
        self._stop_detail = ''
        self._retract_since_ns: int | None = None  # the stamp a retraction began at
        self._last_reading_n = math.nan
        self._last_error_n = math.nan
        self.samples = 0
        self.skipped = 0  # samples taken behind a newer one (real time, after a stall)
        self._last_watch_ns: int | None = None
        self._graced = False  # the last watch was let off (see watch)

    # -- configuration ----------------------------------------------------------------------

    @property
    def config(self) -> ControllerConfig:
        return self._config

    @property
    def law(self) -> ForceLaw:
        return self._law

    @property
    def stop(self) -> StopReason:
        return self._stop

    @property
    def topic(self) -> TopicReference:
        """The desired force from ~/desired_wrench (used while ``config.use_topic``)."""
        return self._topic

    @property
    def arm(self) -> ArmCommand:
        return self._arm

    @property
    def last_stamp_ns(self) -> int | None:
        """The stamp of the last controlled sample (ns), None before the first."""
        return self._time_base.last_ns

    @property
    def held_command(self) -> float:
        """The command the arm holds now: while stopped, the safe stop's (zero velocity, or the
        position measured when it latched)."""
        return self._last_command

    @property
    def watch_period_ns(self) -> int:
        """How often :meth:`watch` should be called (ns): a quarter of the timeout, at least 1 ms."""
        return max(self._limits.sensor_timeout_ns // 4, 1_000_000)

    def warm_up(self) -> None:
        """Run every compiled kernel of a sample once now, not on the first sample: a kernel
        compiles on its first call in a process whose cache does not hold it yet (a fresh clone,
        an edited source), which takes 0.1-1 s. A spare core of the same configuration serves
        a few samples, its staleness watch and its status: the whole path, whatever it calls."""
        spare = ControllerCore(self._config)
        period_ns = round(self._config.period_s * 1e9)
        for n in range(1, 4):
            spare.sample(n * period_ns, 0.0, n * period_ns, position_m=0.0)
        spare.watch(4 * period_ns, found_sample=False)
        spare.status()

    def configure(self, config: ControllerConfig) -> None:
        """Swap in new law/reference settings live (bumpless; the limits, period and command interface are fixed)."""
        self._law.set_params(config.law)
        if (
            config.reference != self._config.reference
            or config.feedforward != self._config.feedforward
            or config.use_topic != self._config.use_topic
        ):
            self._reference = Reference(config.reference, config.period_s, config.feedforward)
            self._time_base.restart()  # the new trajectory starts at the next sample
            self._law.restart_blend()
        self._time_base.period_s = config.period_s
        self._config = config

    # -- samples ----------------------------------------------------------------------------

    def skip(self, reading_n: float) -> None:
        """A sample taken behind a newer one: safety-checked, not controlled."""
        self.samples += 1
        self.skipped += 1
        self._judge(reading_n)

    def sample(
        self,
        stamp_ns: int,
        reading_n: float,
        clock_ns: int,
        sim_time: bool = False,
        position_m: float = math.nan,
    ) -> Answer | None:
        """One reading (N) stamped ``stamp_ns``, arrived at ``clock_ns`` (node clock, ns).

        ``sim_time``: the clock is simulated, and may lag the stamps (judge staleness by the
        newer). ``position_m``: the joint's measured position (m), which the position interface
        integrates from. None: the sample is ignored (a repeated stamp) and needs no answer.
        """
        if math.isfinite(position_m):
            self._last_position_m = position_m
        # Every reading is the sensor's, whatever its stamp says: a non-finite or over-limit one
        # latches the stop even when its stamp keeps it from being controlled.
        verdict = self._judge(reading_n)
        time_base = self._time_base
        last = time_base.last_ns
        arrival = time_base.arrive(stamp_ns)
        if arrival is Arrival.REPEATED:
            # A repeated stamp is no sign of a live sensor: the staleness watch stays as it is.
            self.notices.append(Notice('ignored', f'ignored a repeated wrench stamped {stamp_ns} ns', 'repeated'))
            return None
        if arrival is Arrival.BEHIND:
            # Not controlled; answered with the command the servo already holds (a lockstep
            # stage waits for an answer to every sample).
            self.notices.append(
                Notice(
                    'ignored',
                    f'ignored a wrench stamped {stamp_ns} ns, before the last one ({last} ns); '
                    'holding the last command',
                    'back',
                )
            )
            return Answer(self._last_command, None)
        if arrival is Arrival.NEW_BASE:
            self.notices.append(
                Notice(
                    'warn',
                    f'wrench stamps went back from {last} to {stamp_ns} ns: restarting the law and the reference',
                )
            )
            self._restart()
        self.samples += 1
        self._last_sample_clock_ns = max(clock_ns, stamp_ns) if sim_time else clock_ns
        self._last_reading_n = reading_n
        if verdict != StopReason.NON_FINITE and not self._law.in_contact:
            self._tare_window.append(reading_n)
        t = time_base.time_s
        desired, rate = self._topic.sample(clock_ns) if self._config.use_topic else self._reference.sample(t)
        force = reading_n - self._bias_n
        if self._retract_since_ns is not None:
            velocity = self._retract(stamp_ns, reading_n, verdict)
        elif self._stop:
            velocity = 0.0
        else:
            velocity = self._law.step(force, desired, rate, time_base.since_s)
            self._last_error_n = force - desired
        command = self._arm.step(velocity, self._last_position_m, self._latched)
        self._law.set_lead_limited(self._arm.lead_limited)
        self._last_command = command
        law = self._law
        flags = law.flags | (FLAG_RETRACTING if self._retract_since_ns is not None else 0)
        state = (
            stamp_ns / 1e9,
            t,
            desired,
            rate,
            force,
            force - desired,
            velocity,
            command,
            law.gamma_hat,
            float(CONTROLLERS.index(law.params.controller)),
            float(flags),
            float(self._stop),
        )
        return Answer(command, state)

    def _restart(self) -> None:
        """The law, and the arm's position reference, start afresh (the reference's time base is the caller's)."""
        self._law.reset()
        self._arm.restart()

    def desired_force(self, stamp_ns: int, force_n: float, clock_ns: int) -> str | None:
        """One ~/desired_wrench message (its force along the axis, N): None if taken, else why not."""
        return self._topic.receive(stamp_ns, force_n, clock_ns)

    def watch(self, now_ns: int, found_sample: bool) -> bool:
        """The staleness check, every :attr:`watch_period_ns` of the node clock.

        ``found_sample``: a sample was waiting when the check began (it has been served since).
        True: the stop is latched and the held zero should be published again.
        """
        if found_sample:
            # A sample waiting now is a live sensor, whatever serving it cost: the check is made
            # at the time it was found (a process's first serve can take a hundred milliseconds).
            stalled = self._graced = False
        else:
            # This check itself late by whole periods: the process was not running (descheduled,
            # stopped). Its DDS threads were not either, so samples may still be on their way:
            # judge at the next check, not now - once; a process that never runs on time still stops.
            late = self._last_watch_ns is not None and now_ns - self._last_watch_ns > 2 * self.watch_period_ns
            stalled = self._graced = late and not self._graced
        self._last_watch_ns = now_ns
        if self._latched:
            return True
        last = self._last_sample_clock_ns
        if not found_sample and last is not None and not stalled:
            if is_stale(last, now_ns, self._limits.sensor_timeout_ns):
                self._latch(StopReason.STALE, f'last sample {(now_ns - last) / 1e6:.1f} ms ago')
        return False

    # -- safety -----------------------------------------------------------------------------

    @property
    def _latched(self) -> bool:
        """Stopped, and not retracting: zero velocity until reset."""
        return bool(self._stop) and self._retract_since_ns is None

    def _verdict(self, reading_n: float) -> int:
        """The stop ``reading_n`` (N) calls for, a StopReason code (0: none)."""
        limits = self._limits
        return reading_stop(limits.force_limit_n, limits.sensor_range_n, self._bias_n, reading_n)

    def _judge(self, reading_n: float) -> int:
        """The sample's one verdict on ``reading_n`` (N): latched here unless moot, returned for the rest."""
        verdict = self._verdict(reading_n)
        # While retracting, an over-limit reading is what is being left; a non-finite one ends it.
        if verdict and not self._latched and (verdict == StopReason.NON_FINITE or self._retract_since_ns is None):
            self._latch(StopReason(verdict), reading_stop_detail(verdict, reading_n, self._bias_n, self._limits))
        return verdict

    def _latch(self, reason: StopReason, detail: str) -> None:
        if self._latched:
            return
        self._retract_since_ns = None  # a stale or non-finite force ends a retraction too
        self._stop = reason
        self._stop_detail = detail
        self._last_command = self._arm.step(0.0, self._last_position_m, True)  # the held stop
        self.notices.append(
            Notice('stop', f'safe stop: {reason.description} ({detail}); {self._holding()} until ~/reset')
        )

    def _holding(self) -> str:
        """What the arm is told while the stop is latched, in words."""
        if self._config.command.interface == 'position':
            return f'holding the joint at {self._last_command:.6g} m, its position when the stop latched'
        return 'commanding zero velocity'

    def _retract(self, stamp_ns: int, reading_n: float, verdict: int) -> float:
        """The command of one sample of the retraction (m/s): away from the surface.

        ``verdict``: the sample's, from :meth:`_judge` (over-range, over-force or none). The
        law's convention: a positive xd_dot presses harder. Inside the limits: zero for this
        sample, and the law and the reference start afresh at the next.
        """
        assert self._retract_since_ns is not None
        if not verdict:
            self._retract_since_ns = None
            self._stop = StopReason.RUNNING
            self._stop_detail = ''
            self._restart()
            self._time_base.restart()
            message = f'retracted: reading {reading_n:.6g} N is inside the limits; control resumes'
            self.notices.append(Notice('info', message))
            return 0.0
        timeout_ns = self._limits.retract_timeout_ns
        if stamp_ns - self._retract_since_ns > timeout_ns:
            self._retract_since_ns = None
            self._stop = StopReason.RUNNING
            detail = reading_stop_detail(verdict, reading_n, self._bias_n, self._limits)
            self._latch(
                StopReason(verdict), f'{detail}, still after retracting for {timeout_ns / 1e9:g} s (retract_timeout_s)'
            )
            return 0.0
        return -self._limits.retract_speed_m_per_s

    # -- requests ---------------------------------------------------------------------------

    def reset(self, now_ns: int) -> tuple[bool, str]:
        """Clear a latched stop (or start a retraction); whether it was done, and why."""
        last = self._last_sample_clock_ns
        if last is not None and is_stale(last, now_ns, self._limits.sensor_timeout_ns):
            return False, 'not reset: the force is still stale (no recent sample)'
        if self._retract_since_ns is not None:
            return True, 'retracting already; control resumes once the force is inside the limits'
        if self._stop and not math.isfinite(self._last_reading_n):
            return False, f'not reset: the last reading is {self._last_reading_n} (not finite)'
        verdict = self._verdict(self._last_reading_n) if self._stop else 0
        if verdict and self._time_base.last_ns is not None:
            # Still pressing too hard: a plain reset would latch again at the next sample.
            self._retract_since_ns = self._time_base.last_ns
            detail = reading_stop_detail(verdict, self._last_reading_n, self._bias_n, self._limits)
            message = (
                f'retracting at {self._limits.retract_speed_m_per_s:g} m/s (retract_speed_m_per_s) until the '
                f'force is inside the limits ({detail}); control resumes then'
            )
            self.notices.append(Notice('info', message))
            return True, message
        was = self._stop.description
        self._stop = StopReason.RUNNING
        self._stop_detail = ''
        self._restart()
        self._time_base.restart()
        message = f'reset (was: {was}); the law and the reference restart at the next sample'
        self.notices.append(Notice('info', message))
        return True, message

    def tare(self) -> tuple[bool, str]:
        """Zero the sensor bias from the last readings out of contact; whether it was done, and why."""
        window = self._tare_window
        if self._law.in_contact:
            return False, 'not tared: in contact; tare only off the surface'
        if len(window) < (window.maxlen or 1):
            return False, f'not tared: {len(window)} readings out of contact so far, need {window.maxlen}'
        self._bias_n = sum(window) / len(window)
        message = f'tared: bias {self._bias_n:.6g} N'
        self.notices.append(Notice('info', message))
        return True, message

    def status(self) -> Status:
        """The state for /diagnostics."""
        law = self._law
        if self._retract_since_ns is not None:
            level = 'warn'
            message = (
                f'retracting at {self._limits.retract_speed_m_per_s:g} m/s from a safe stop: '
                f'{self._stop.description} ({self._stop_detail})'
            )
        elif self._stop:
            level, message = 'error', f'safe stop: {self._stop.description} ({self._stop_detail})'
        elif self.samples == 0:
            level, message = 'warn', 'no force samples yet'
        elif self._config.use_topic and self._topic.is_stale(self._last_sample_clock_ns or 0):
            level = 'warn'
            message = (
                f'desired force stale: holding f_d = {self._topic.value_n:.6g} N with fd_dot = 0 '
                f'(no ~/desired_wrench within {self._config.topic.timeout_ns / 1e9:g} s, reference.topic_timeout_s)'
            )
        elif self._arm.lead_limited:
            level = 'warn'
            message = (
                f'position reference held {self._config.command.max_lead_m:g} m ahead of the joint '
                '(max_lead_m): the joint is not following; adaptation frozen'
            )
        else:
            level = 'ok'
            message = f'{law.params.controller} {"in contact" if law.in_contact else "approaching"}'
        values: dict[str, object] = {
            'controller': law.params.controller,
            'k_f': law.params.k_f,
            'gamma_hat': law.gamma_hat,
            'in_contact': law.in_contact,
            'samples': self.samples,
            'skipped_samples': self.skipped,
            'force_error_n': self._last_error_n,
            'bias_n': self._bias_n,
            'safe_stop': int(self._stop),
            'command_interface': self._config.command.interface,
            'lead_limited_commands': self._arm.lead_limited_count,
            'reference': 'topic' if self._config.use_topic else self._config.reference.type,
            'desired_wrench_messages': self._topic.accepted,
            'desired_wrench_stale_events': self._topic.stale_events,
        }
        return Status(level, message, values)
