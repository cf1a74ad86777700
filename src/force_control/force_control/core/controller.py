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

Time base: the reference runs on the samples' stamps, t = stamp - stamp of the first sample
after start, reset or a reference change. A repeated stamp is ignored; one stamped before the
last is answered with the command already held; a second one that follows it, more than the
sensor timeout back, is a new time base (a restarted lockstep stage, a looped bag) and
restarts the law and the reference. Every reading is safety-checked whatever its stamp.

What the node must say or do is left in :attr:`ControllerCore.notices` (no logging here).
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field

from force_control.core.laws import CONTROLLERS, ForceLaw, LawParams
from force_control.core.reference import Reference, ReferenceParams
from force_control.core.safety import FLAG_RETRACTING, SafetyLimits, StopReason, is_stale, reading_stop


@dataclass(frozen=True)
class ControllerConfig:
    """The law, the reference and the feed-forward mode of one controller set-up, and its limits."""

    law: LawParams
    reference: ReferenceParams
    feedforward: str = 'secant'
    limits: SafetyLimits = field(default_factory=SafetyLimits)
    period_s: float = 1e-3  # nominal sample period: the feed-forward horizon, the first sample's


@dataclass(frozen=True)
class Answer:
    """What one sample is answered with: the command (m/s), and the state row if it was controlled."""

    command_m_per_s: float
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
        self._tare_window: deque[float] = deque(maxlen=self._limits.tare_samples)
        self.notices: list[Notice] = []
        self._origin_ns: int | None = None  # reference time origin (a sample stamp)
        self._last_stamp_ns: int | None = None
        self._back_stamp_ns: int | None = None  # an ignored sample stamped before the last one
        self._last_command = 0.0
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
    def watch_period_ns(self) -> int:
        """How often :meth:`watch` should be called (ns): a quarter of the timeout, at least 1 ms."""
        return max(self._limits.sensor_timeout_ns // 4, 1_000_000)

    def warm_up(self) -> None:
        """Run the compiled kernels once now, not on the first sample (a cold start takes ~1 s)."""
        ForceLaw(self._config.law).step(0.0, 0.0, 0.0, self._config.period_s)
        self._reference.sample(0.0)
        reading_stop(1.0, 2.0, 0.0, 0.0)
        is_stale(0, 0, 1)

    def configure(self, config: ControllerConfig) -> None:
        """Swap in new law/reference settings live (bumpless; the limits and period are fixed)."""
        self._law.set_params(config.law)
        if config.reference != self._config.reference or config.feedforward != self._config.feedforward:
            self._reference = Reference(config.reference, config.period_s, config.feedforward)
            self._origin_ns = None  # the new trajectory starts at the next sample
            self._law.restart_blend()
        self._config = config

    # -- samples ----------------------------------------------------------------------------

    def skip(self, reading_n: float) -> None:
        """A sample taken behind a newer one: safety-checked, not controlled."""
        self.samples += 1
        self.skipped += 1
        self._check_reading(reading_n)

    def sample(self, stamp_ns: int, reading_n: float, clock_ns: int, sim_time: bool = False) -> Answer | None:
        """One reading (N) stamped ``stamp_ns``, arrived at ``clock_ns`` (node clock, ns).

        ``sim_time``: the clock is simulated, and may lag the stamps (judge staleness by the
        newer). None: the sample is ignored (a repeated stamp) and needs no answer.
        """
        # Every reading is the sensor's, whatever its stamp says: a non-finite or over-limit one
        # latches the stop even when its stamp keeps it from being controlled.
        self._check_reading(reading_n)
        last = self._last_stamp_ns
        if last is not None and stamp_ns == last:
            # A repeated stamp is no sign of a live sensor: the staleness watch stays as it is.
            self.notices.append(Notice('ignored', f'ignored a repeated wrench stamped {stamp_ns} ns', 'repeated'))
            return None
        if last is not None and stamp_ns < last:
            back, self._back_stamp_ns = self._back_stamp_ns, stamp_ns
            # A new time base jumps back by far more than the sensor timeout; a few milliseconds
            # back is one odd sample ahead of the rest (another publisher stamping with its clock).
            if back is None or stamp_ns <= back or last - stamp_ns <= self._limits.sensor_timeout_ns:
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
            self.notices.append(
                Notice(
                    'warn',
                    f'wrench stamps went back from {last} to {stamp_ns} ns: restarting the law and the reference',
                )
            )
            self._law.reset()
            self._origin_ns = None
            self._last_stamp_ns = last = None
        self._back_stamp_ns = None
        self.samples += 1
        self._last_sample_clock_ns = max(clock_ns, stamp_ns) if sim_time else clock_ns
        since = self._config.period_s if last is None else (stamp_ns - last) / 1e9
        self._last_stamp_ns = stamp_ns
        self._last_reading_n = reading_n
        if math.isfinite(reading_n) and not self._law.in_contact:
            self._tare_window.append(reading_n)
        if self._origin_ns is None:
            self._origin_ns = stamp_ns
        t = (stamp_ns - self._origin_ns) / 1e9
        desired, rate = self._reference.sample(t)
        force = reading_n - self._bias_n
        if self._retract_since_ns is not None:
            command = self._retract(stamp_ns, reading_n)
        elif self._stop:
            command = 0.0
        else:
            command = self._law.step(force, desired, rate, since)
            self._last_error_n = force - desired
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
            command,
            law.gamma_hat,
            float(CONTROLLERS.index(law.params.controller)),
            float(flags),
            float(self._stop),
        )
        return Answer(command, state)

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

    def _over_limit(self, reading_n: float) -> tuple[StopReason, str] | None:
        """The stop a finite reading calls for (over-range, over-force), or None."""
        limits = self._limits
        code = reading_stop(limits.force_limit_n, limits.sensor_range_n, self._bias_n, reading_n)
        if code == StopReason.OVER_RANGE:
            return StopReason.OVER_RANGE, f'reading {reading_n:.6g} N, range +-{limits.sensor_range_n:g} N'
        if code == StopReason.OVER_FORCE:
            force = abs(reading_n - self._bias_n)
            return StopReason.OVER_FORCE, f'|f| = {force:.6g} N > force_limit_n = {limits.force_limit_n:g} N'
        return None

    def _check_reading(self, reading_n: float) -> None:
        if self._latched:
            return
        if not math.isfinite(reading_n):
            self._latch(StopReason.NON_FINITE, f'reading {reading_n}')
            return
        over = self._over_limit(reading_n)
        if over is not None and self._retract_since_ns is None:
            self._latch(*over)  # while retracting, an over-limit reading is what is being left

    def _latch(self, reason: StopReason, detail: str) -> None:
        if self._latched:
            return
        self._retract_since_ns = None  # a stale or non-finite force ends a retraction too
        self._stop = reason
        self._stop_detail = detail
        self._last_command = 0.0
        self.notices.append(
            Notice('stop', f'safe stop: {reason.description} ({detail}); commanding zero velocity until ~/reset')
        )

    def _retract(self, stamp_ns: int, reading_n: float) -> float:
        """The command of one sample of the retraction (m/s): away from the surface.

        The law's convention: a positive xd_dot presses harder. Inside the limits: zero for this
        sample, and the law and the reference start afresh at the next.
        """
        assert self._retract_since_ns is not None
        over = self._over_limit(reading_n)
        if over is None:
            self._retract_since_ns = None
            self._stop = StopReason.RUNNING
            self._stop_detail = ''
            self._law.reset()
            self._origin_ns = None
            message = f'retracted: reading {reading_n:.6g} N is inside the limits; control resumes'
            self.notices.append(Notice('info', message))
            return 0.0
        timeout_ns = self._limits.retract_timeout_ns
        if stamp_ns - self._retract_since_ns > timeout_ns:
            self._retract_since_ns = None
            self._stop = StopReason.RUNNING
            self._latch(over[0], f'{over[1]}, still after retracting for {timeout_ns / 1e9:g} s (retract_timeout_s)')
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
        over = self._over_limit(self._last_reading_n) if self._stop else None
        if over is not None and self._last_stamp_ns is not None:
            # Still pressing too hard: a plain reset would latch again at the next sample.
            self._retract_since_ns = self._last_stamp_ns
            message = (
                f'retracting at {self._limits.retract_speed_m_per_s:g} m/s (retract_speed_m_per_s) until the '
                f'force is inside the limits ({over[1]}); control resumes then'
            )
            self.notices.append(Notice('info', message))
            return True, message
        was = self._stop.description
        self._stop = StopReason.RUNNING
        self._stop_detail = ''
        self._law.reset()
        self._origin_ns = None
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
        }
        return Status(level, message, values)
