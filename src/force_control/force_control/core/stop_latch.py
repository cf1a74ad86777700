"""The safe stop as a state machine (pure): latch, retraction, staleness watch and reset.

A stale force (no sample within ``sensor_timeout_ns``), a non-finite reading, a reading at the
sensor range or one above ``force_limit_n`` latches a stop (:class:`StopReason`): the arm
holds its safe command until :meth:`StopLatch.reset`. A reset while the force is still over
the limit retracts the axis at ``retract_speed_m_per_s`` until the reading is inside the
limits (then control restarts); still over after ``retract_timeout_ns``, the stop latches again.

A ride-through (``stale_resume_ns`` > 0): a stale stop holds the arm as any stop does, but when
the samples come back within ``stale_resume_ns`` of the last one, with a reading inside the
limits, it clears by itself and the controller goes on (:meth:`StopLatch.arrived` says so);
a longer gap, or a bad reading first, leaves it latched until reset.

The controller core owns one and acts on it through two callbacks: ``hold()`` commands the
arm's safe stop and says in words what it holds; ``restart()`` starts the law and the
reference afresh. What the node must say goes into the core's notices.
"""

from __future__ import annotations

import math
from collections.abc import Callable

from force_control.core.outputs import Notice
from force_control.core.safety import SafetyLimits, StopReason, is_stale, reading_stop, reading_stop_detail


class StopLatch:
    """Why the axis is stopped, if it is, and whether it is retracting (see the module docstring)."""

    def __init__(
        self, limits: SafetyLimits, notices: list[Notice], hold: Callable[[], str], restart: Callable[[], None]
    ) -> None:
        self._limits = limits
        self._notices = notices
        self._hold = hold
        self._restart = restart
        self.reason = StopReason.RUNNING
        self.detail = ''
        self.retract_since_ns: int | None = None  # the stamp a retraction began at
        self.bias_n = 0.0  # the sensor's tared bias (N): the limits apply to the reading less it
        self.last_sample_clock_ns: int | None = None  # the clock when the last sample came
        self.last_reading_n = math.nan
        self._last_watch_ns: int | None = None
        self._graced = False  # the last watch was let off (see watch)
        self.resumable = False  # a stale stop that may still ride through
        self.ride_throughs = 0  # stale stops that did

    @property
    def latched(self) -> bool:
        """Stopped, and not retracting: the safe command until reset."""
        return bool(self.reason) and self.retract_since_ns is None

    @property
    def retracting(self) -> bool:
        return self.retract_since_ns is not None

    def arrived(self, clock_ns: int, reading_n: float) -> bool:
        """A sample to be controlled came at ``clock_ns`` (ns) with ``reading_n`` (N), judged
        already (:meth:`judge`). True: it ends a stale stop that rode through, and is controlled."""
        last = self.last_sample_clock_ns
        self.last_sample_clock_ns = clock_ns
        self.last_reading_n = reading_n
        if not self.resumable or last is None:
            return False
        gap_ms = (clock_ns - last) / 1e6
        if is_stale(last, clock_ns, self._limits.stale_resume_ns):
            self._stays(gap_ms)
            return False
        self.resumable = False
        self.reason = StopReason.RUNNING
        self.detail = ''
        self.ride_throughs += 1
        self._notices.append(
            Notice(
                'warn',
                f'stale force rode through: no sample for {gap_ms:.1f} ms, within stale_resume_ms = '
                f'{self._limits.stale_resume_ns / 1e6:g} ms; control resumes where the reference stopped '
                f'({self.ride_throughs} so far)',
            )
        )
        return True

    def _stays(self, gap_ms: float) -> None:
        """The stale stop is past riding through: it stays latched until reset."""
        self.resumable = False
        self._notices.append(
            Notice(
                'stop',
                f'safe stop stays: no sample for {gap_ms:.1f} ms, longer than stale_resume_ms = '
                f'{self._limits.stale_resume_ns / 1e6:g} ms; held until ~/reset',
            )
        )

    def verdict(self, reading_n: float) -> int:
        """The stop ``reading_n`` (N) calls for, a StopReason code (0: none)."""
        limits = self._limits
        return reading_stop(limits.force_limit_n, limits.sensor_range_n, self.bias_n, reading_n)

    def judge(self, reading_n: float) -> int:
        """The sample's one verdict on ``reading_n`` (N): latched here unless moot, returned for the rest."""
        verdict = self.verdict(reading_n)
        if verdict and self.resumable:
            # The samples are back, but bad: this stop replaces the stale one, and stays.
            self.resumable = False
            self.reason = StopReason.RUNNING
        # While retracting, an over-limit reading is what is being left; a non-finite one ends it.
        if verdict and not self.latched and (verdict == StopReason.NON_FINITE or self.retract_since_ns is None):
            self.latch(StopReason(verdict), reading_stop_detail(verdict, reading_n, self.bias_n, self._limits))
        return verdict

    def latch(self, reason: StopReason, detail: str) -> None:
        if self.latched:
            return
        self.retract_since_ns = None  # a stale or non-finite force ends a retraction too
        self.reason = reason
        self.detail = detail
        holding = self._hold()
        resume_ms = self._limits.stale_resume_ns / 1e6
        self.resumable = reason is StopReason.STALE and resume_ms > 0
        until = (
            f'until samples return within stale_resume_ms = {resume_ms:g} ms of the last (then control '
            'resumes by itself), else until ~/reset'
            if self.resumable
            else 'until ~/reset'
        )
        self._notices.append(Notice('stop', f'safe stop: {reason.description} ({detail}); {holding} {until}'))

    def watch(self, now_ns: int, found_sample: bool, period_ns: int) -> bool:
        """The staleness check, every ``period_ns`` of the node clock (see ControllerCore.watch).

        True: the stop is latched and the held command should be published again.
        """
        if found_sample:
            # A sample waiting now is a live sensor, whatever serving it cost: the check is made
            # at the time it was found (a process's first serve can take a hundred milliseconds).
            stalled = self._graced = False
        else:
            # This check itself late by whole periods: the process was not running (descheduled,
            # stopped). Its DDS threads were not either, so samples may still be on their way:
            # judge at the next check, not now - once; a process that never runs on time still stops.
            late = self._last_watch_ns is not None and now_ns - self._last_watch_ns > 2 * period_ns
            stalled = self._graced = late and not self._graced
        self._last_watch_ns = now_ns
        last = self.last_sample_clock_ns
        if self.resumable and last is not None and is_stale(last, now_ns, self._limits.stale_resume_ns):
            self._stays((now_ns - last) / 1e6)
        if self.latched:
            return True
        if not found_sample and last is not None and not stalled:
            if is_stale(last, now_ns, self._limits.sensor_timeout_ns):
                self.latch(StopReason.STALE, f'last sample {(now_ns - last) / 1e6:.1f} ms ago')
        return False

    def retract(self, stamp_ns: int, reading_n: float, verdict: int) -> float:
        """The command of one sample of the retraction (m/s): away from the surface.

        ``verdict``: the sample's, from :meth:`judge` (over-range, over-force or none). The
        law's convention: a positive xd_dot presses harder. Inside the limits: zero for this
        sample, and control restarts at the next.
        """
        assert self.retract_since_ns is not None
        if not verdict:
            self.retract_since_ns = None
            self.reason = StopReason.RUNNING
            self.detail = ''
            self._restart()
            message = f'retracted: reading {reading_n:.6g} N is inside the limits; control resumes'
            self._notices.append(Notice('info', message))
            return 0.0
        timeout_ns = self._limits.retract_timeout_ns
        if stamp_ns - self.retract_since_ns > timeout_ns:
            self.retract_since_ns = None
            self.reason = StopReason.RUNNING
            detail = reading_stop_detail(verdict, reading_n, self.bias_n, self._limits)
            self.latch(
                StopReason(verdict), f'{detail}, still after retracting for {timeout_ns / 1e9:g} s (retract_timeout_s)'
            )
            return 0.0
        return -self._limits.retract_speed_m_per_s

    def reset(self, now_ns: int, last_stamp_ns: int | None) -> tuple[bool, str]:
        """Clear a latched stop (or start a retraction from ``last_stamp_ns``, the last
        controlled sample's stamp); whether it was done, and why."""
        limits = self._limits
        last = self.last_sample_clock_ns
        if last is not None and is_stale(last, now_ns, limits.sensor_timeout_ns):
            return False, 'not reset: the force is still stale (no recent sample)'
        if self.retract_since_ns is not None:
            return True, 'retracting already; control resumes once the force is inside the limits'
        if self.reason and not math.isfinite(self.last_reading_n):
            return False, f'not reset: the last reading is {self.last_reading_n} (not finite)'
        verdict = self.verdict(self.last_reading_n) if self.reason else 0
        if verdict and last_stamp_ns is not None:
            # Still pressing too hard: a plain reset would latch again at the next sample.
            self.retract_since_ns = last_stamp_ns
            detail = reading_stop_detail(verdict, self.last_reading_n, self.bias_n, limits)
            message = (
                f'retracting at {limits.retract_speed_m_per_s:g} m/s (retract_speed_m_per_s) until the '
                f'force is inside the limits ({detail}); control resumes then'
            )
            self._notices.append(Notice('info', message))
            return True, message
        was = self.reason.description
        self.reason = StopReason.RUNNING
        self.detail = ''
        self._restart()
        message = f'reset (was: {was}); the law and the reference restart at the next sample'
        self._notices.append(Notice('info', message))
        return True, message
