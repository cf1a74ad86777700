"""The controller core: the law behind the safe stop, the time base, tare and reset (pure).

What ``outer_force_controller`` does with a force reading, without ROS (as control_toolbox's
``Pid`` is to ``PidROS``): the node decodes a wrench, calls :meth:`ControllerCore.sample` with
its stamp (integer ns), the axial force (N) and the node clock (ns), and publishes what comes
back (force_control.core.outputs) - the arm's command and one row of
``force_control.protocol.STATE_FIELDS``. The offline simulator's step-by-step loop drives this
same class, and its compiled loop calls the same ``force_control.core.safety`` kernels, so a
simulated run stops where the graph would.

Safety: the stop, its retraction and the staleness watch are force_control.core.stop_latch's;
every reading is checked there, whatever its stamp: one verdict per sample serves the latch
and the retraction alike.

Time base (force_control.core.timebase): the reference runs on the samples' stamps; a repeated
stamp is ignored, one stamped before the last is answered with the command already held, and a
new time base restarts the law and the reference. A stale stop that rides through
(``stale_resume_ms``) goes on with the reference where it stopped, the law's estimate and
contact mode kept, and the feed-forward blended in from the rest the arm was held at.

What the node must say or do is left in :attr:`ControllerCore.notices` (no logging here).
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from force_control.core.command import ArmCommand, CommandParams
from force_control.core.joint_command import JointCommand, JointSpaceParams
from force_control.core.laws import CONTROLLERS, ForceLaw, LawParams
from force_control.core.motion import ContactGate, MotionTarget
from force_control.core.normal import NormalEstimate, NormalParams
from force_control.core.outputs import Answer, Notice, Status
from force_control.core.reference import Reference, ReferenceParams
from force_control.core.safety import FLAG_RETRACTING, SafetyLimits, StopReason
from force_control.core.stop_latch import StopLatch
from force_control.core.timebase import Arrival, RateWatch, TimeBase
from force_control.core.topic_reference import TopicReference, TopicReferenceParams


@dataclass(frozen=True)
class ControllerConfig:
    """The law, the reference and the feed-forward mode of one controller set-up, and its limits.

    Built by force_control.config from the parameter rows (force_control.params), which hold
    every default; code that needs a variant starts from force_control.config.DEFAULTS.
    """

    law: LawParams
    reference: ReferenceParams
    feedforward: str
    limits: SafetyLimits
    period_s: float  # nominal sample period: the feed-forward horizon, the first sample's interval
    command: CommandParams
    # The desired force from ~/desired_wrench instead of ``reference`` (reference.type topic).
    use_topic: bool
    topic: TopicReferenceParams
    # The unit vector of the sensor frame the wrench's force is projected on (read-only).
    force_axis: tuple[float, float, float]
    arm: JointSpaceParams  # the joint interfaces' kinematics settings
    normal: NormalParams  # the force axis on the surface's normal (joint interfaces)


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
        # The joint interfaces: their kinematics (attached once the robot description is in), the
        # joints measured at the last sample, and the last joint command sent.
        self._joints: JointCommand | None = None
        self._last_joints: npt.NDArray[np.float64] | None = None
        self._last_joint_command: npt.NDArray[np.float64] | None = None
        # Where the tool goes in the five components the law does not own (joint interfaces).
        self.motion: MotionTarget | None = None
        self.contact_gate: ContactGate | None = None
        # The surface's normal, with normal.tracking (joint interfaces, once attached).
        self.normal: NormalEstimate | None = None
        self._tare_window: deque[float] = deque(maxlen=self._limits.tare_samples)
        self.notices: list[Notice] = []
        self._time_base = TimeBase(self._limits.sensor_timeout_ns, config.period_s)
        self._rate = RateWatch(config.period_s)
        self._last_command = 0.0  # the arm's, in its interface's unit
        self._latch = StopLatch(self._limits, self.notices, self._hold, self._restart_control)
        self._last_error_n = math.nan
        self.samples = 0
        self.skipped = 0  # samples taken behind a newer one (real time, after a stall)

    # -- configuration ----------------------------------------------------------------------

    @property
    def config(self) -> ControllerConfig:
        return self._config

    @property
    def law(self) -> ForceLaw:
        return self._law

    @property
    def stop(self) -> StopReason:
        return self._latch.reason

    @property
    def ride_throughs(self) -> int:
        """Stale stops that rode through (``stale_resume_ms``) so far."""
        return self._latch.ride_throughs

    @property
    def topic(self) -> TopicReference:
        """The desired force from ~/desired_wrench (used while ``config.use_topic``)."""
        return self._topic

    @property
    def arm(self) -> ArmCommand:
        return self._arm

    @property
    def joints(self) -> JointCommand | None:
        """The joint interfaces' command (None before :meth:`attach`, and on the 1-D interfaces)."""
        return self._joints

    def attach(self, joints: JointCommand) -> None:
        """The joint interfaces' kinematics, once the arm's description is known: samples need it."""
        if not self._config.command.kinematic:
            msg = f'command_interface {self._config.command.interface!r} takes no joint command'
            raise ValueError(msg)
        self._joints = joints
        self._last_joint_command = joints.held
        arm = self._config.arm
        chain = joints.chain
        reach = (chain.shoulder_m, chain.reach_m)
        self.motion = MotionTarget(arm.target_timeout_ns, arm.base_frame, arm.max_speed_m_per_s, reach)
        self.contact_gate = ContactGate(arm.contact_lost_ns)
        if self._config.normal.tracking:
            self.normal = NormalEstimate(self._config.normal, np.array(self._config.force_axis))
            self.normal.warm_up()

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
    def held_joints(self) -> npt.NDArray[np.float64] | None:
        """The joint interfaces' command the arm holds now (None before :meth:`attach`)."""
        return None if self._last_joint_command is None else self._last_joint_command.copy()

    def exit_joints(self, measured_rad: npt.NDArray[np.float64] | None = None) -> npt.NDArray[np.float64] | None:
        """The joint interfaces' command to leave the arm with: zero velocities, or the joints'
        measured positions (``measured_rad``, else the last sample's); None if there is none."""
        if self._joints is None:
            return None
        measured = measured_rad if measured_rad is not None else self._last_joints
        return self._joints.exit_command(np.full(self._joints.joints, math.nan) if measured is None else measured)

    def exit_command(self, measured_m: float = math.nan) -> float | None:
        """The command to leave the arm with when the controller ends: zero velocity (velocity,
        twist), or for the position interface the joint's measured position (m: ``measured_m``,
        else the last sample's) - None if no position was ever measured, so none can be held."""
        if self._config.command.interface != 'position':
            return 0.0
        position = measured_m if math.isfinite(measured_m) else self._last_position_m
        return position if math.isfinite(position) else None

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
        self._rate.period_s = config.period_s
        self._config = config

    # -- samples ----------------------------------------------------------------------------

    def skip(self, reading_n: float) -> None:
        """A sample taken behind a newer one: safety-checked, not controlled."""
        self.samples += 1
        self.skipped += 1
        self._latch.judge(reading_n)

    def sample(
        self,
        stamp_ns: int,
        reading_n: float,
        clock_ns: int,
        sim_time: bool = False,
        position_m: float = math.nan,
        joints_rad: npt.NDArray[np.float64] | None = None,
        force_n: npt.NDArray[np.float64] | None = None,
    ) -> Answer | None:
        """One reading (N) stamped ``stamp_ns``, arrived at ``clock_ns`` (node clock, ns).

        ``sim_time``: the clock is simulated, and may lag the stamps (judge staleness by the
        newer). ``position_m``: the joint's measured position (m), which the position interface
        integrates from. ``joints_rad``: the arm's measured joints (rad, the chain's order), which
        the joint interfaces need (after :meth:`attach`). ``force_n``: the sensor's force (its
        frame, N), which normal.tracking projects on the surface's normal itself instead of
        ``reading_n``. None: the sample is ignored (a repeated stamp) and needs no answer.
        """
        normal = self.normal if force_n is not None and self._joints is not None else None
        if normal is not None:
            assert force_n is not None and self._joints is not None
            reading_n = normal.reading(force_n, self._joints.axis)
        if math.isfinite(position_m):
            self._last_position_m = position_m
        if joints_rad is not None:
            self._last_joints = joints_rad
        # Every reading is the sensor's, whatever its stamp says: a non-finite or over-limit one
        # latches the stop even when its stamp keeps it from being controlled.
        latch = self._latch
        verdict = latch.judge(reading_n)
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
            return Answer(self._last_command, None, self.held_joints)
        if arrival is Arrival.NEW_BASE:
            self.notices.append(
                Notice(
                    'warn',
                    f'wrench stamps went back from {last} to {stamp_ns} ns: restarting the law and the reference',
                )
            )
            self._restart()
        self.samples += 1
        if arrival is Arrival.NEXT and last is not None:
            said = self._rate.observe(time_base.since_s)
            if said is not None:
                self.notices.append(Notice('warn', said))
        if latch.arrived(max(clock_ns, stamp_ns) if sim_time else clock_ns, reading_n):
            # A stale stop rode through: on from where the reference stopped, the arm at rest.
            if arrival is Arrival.NEXT and last is not None:
                time_base.bridge(last)
            self._law.resume_after_hold()
        if verdict != StopReason.NON_FINITE and not self._law.in_contact:
            self._tare_window.append(reading_n)
        t = time_base.time_s
        desired, rate = self._topic.sample(clock_ns) if self._config.use_topic else self._reference.sample(t)
        force = reading_n - latch.bias_n
        if latch.retracting:
            velocity = latch.retract(stamp_ns, reading_n, verdict)
        elif latch.reason:
            velocity = 0.0
        else:
            velocity = self._law.step(force, desired, rate, time_base.since_s)
            self._last_error_n = force - desired
        command = self._arm.step(velocity, self._last_position_m, latch.latched, time_base.since_s)
        limited = self._arm.lead_limited
        joint_command = None
        if self._joints is not None:
            # Under sim time the targets are stamped in the samples' time, and /clock can lag a sample.
            motion_ns = max(clock_ns, stamp_ns) if sim_time else clock_ns
            joint_command = self._joint_step(command, time_base.since_s, motion_ns)
            limited = limited or self._joints.limited
            if normal is not None:
                assert force_n is not None
                chain = self._joints.chain
                touching = self._law.in_contact and not latch.latched
                normal.update(force_n, chain.rotation, chain.position, time_base.since_s, touching, self._joints.axis)
            command = self._last_command if latch.latched else command
        self._law.set_lead_limited(limited)
        self._last_command = command
        law = self._law
        flags = law.flags | (FLAG_RETRACTING if latch.retracting else 0)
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
            float(latch.reason),
        )
        return Answer(command, state, joint_command)

    def _joint_step(self, speed: float, interval_s: float, clock_ns: int) -> npt.NDArray[np.float64]:
        """Every joint's command for the speed along the force axis, integrated over ``interval_s``
        (joint_positions), the other five components toward the target fresh at ``clock_ns``; a
        fault latches the stop."""
        joints = self._joints
        assert joints is not None and self.motion is not None
        if self._last_joints is None:
            msg = 'a joint interface sample without the measured joints (joints_rad)'
            raise ValueError(msg)
        assert self.contact_gate is not None
        target, said = self.contact_gate.gate(self.motion.current(clock_ns), self._law.in_contact, clock_ns)
        if said is not None:
            self.notices.append(Notice('warn' if target is None else 'info', said))
        command = joints.step(speed, self._last_joints, self._latch.latched, interval_s, target)
        if joints.fault is not None:
            self._latch.latch(joints.fault.reason, joints.fault.detail)
            command = joints.held
        self._last_joint_command = command
        return command

    def _restart(self) -> None:
        """The law, and the arm's position reference, start afresh (the reference's time base is the caller's)."""
        self._law.reset()
        self._arm.restart()
        if self._joints is not None:
            self._joints.restart()
        if self.normal is not None and self._joints is not None:
            self.normal.reset()
            self._joints.axis = np.array(self._config.force_axis, dtype=float)

    def _restart_control(self) -> None:
        """After a stop: the law, the arm's position reference and the reference's time base start afresh."""
        self._restart()
        self._time_base.restart()

    def _hold(self) -> str:
        """Command the arm's safe stop; what it is told while the stop is latched, in words."""
        self._last_command = self._arm.step(0.0, self._last_position_m, True)
        if self._joints is not None:
            measured = self._last_joints if self._last_joints is not None else np.full(self._joints.joints, math.nan)
            self._last_joint_command = self._joints.hold(measured)
            if self._config.command.interface == 'joint_positions':
                return 'holding the joints at their positions when the stop latched'
            return 'commanding zero joint velocities'
        if self._config.command.interface == 'position':
            return f'holding the joint at {self._last_command:.6g} m, its position when the stop latched'
        return 'commanding zero velocity'

    def latch(self, reason: StopReason, detail: str) -> None:
        """Latch the safe stop for a reason the node found itself (another commander): as for a reading."""
        self._latch.latch(reason, detail)

    def desired_force(self, stamp_ns: int, force_n: float, clock_ns: int, zero_is_now: bool = False) -> str | None:
        """One ~/desired_wrench message (its force along the axis, N): None if taken, else why not;
        ``zero_is_now``: a stamp of 0 is ``clock_ns`` (the system clock's "now")."""
        return self._topic.receive(stamp_ns, force_n, clock_ns, zero_is_now)

    def watch(self, now_ns: int, found_sample: bool) -> bool:
        """The staleness check, every :attr:`watch_period_ns` of the node clock.

        ``found_sample``: a new sample (not a repeated stamp) was waiting when the check began
        (it has been served since).
        True: the stop is latched and the held command should be published again.
        """
        return self._latch.watch(now_ns, found_sample, self.watch_period_ns)

    # -- requests ---------------------------------------------------------------------------

    def reset(self, now_ns: int) -> tuple[bool, str]:
        """Clear a latched stop (or start a retraction); whether it was done, and why."""
        return self._latch.reset(now_ns, self._time_base.last_ns)

    def tare(self) -> tuple[bool, str]:
        """Zero the sensor bias from the last readings out of contact; whether it was done, and why."""
        window = self._tare_window
        if self._law.in_contact:
            return False, 'not tared: in contact; tare only off the surface'
        if len(window) < (window.maxlen or 1):
            return False, f'not tared: {len(window)} readings out of contact so far, need {window.maxlen}'
        if self.normal is not None:
            # The axis turns: the force vector is tared, and the reading along the axis with it.
            bias = self.normal.tare()
            if bias is None:
                return False, 'not tared: too few force vectors out of contact so far'
            self._latch.bias_n = 0.0
            message = f'tared: bias [{", ".join(f"{b:.6g}" for b in bias)}] N (the force vector: normal.tracking)'
            self.notices.append(Notice('info', message))
            return True, message
        self._latch.bias_n = sum(window) / len(window)
        message = f'tared: bias {self._latch.bias_n:.6g} N'
        self.notices.append(Notice('info', message))
        return True, message

    def status(self) -> Status:
        """The state for /diagnostics."""
        law, latch = self._law, self._latch
        if latch.retracting:
            level = 'warn'
            message = (
                f'retracting at {self._limits.retract_speed_m_per_s:g} m/s from a safe stop: '
                f'{latch.reason.description} ({latch.detail})'
            )
        elif latch.reason:
            level, message = 'error', f'safe stop: {latch.reason.description} ({latch.detail})'
            if latch.resumable:
                message += f'; rides through if samples return within {self._limits.stale_resume_ns / 1e6:g} ms'
        elif self.samples == 0:
            level, message = 'warn', 'no force samples yet'
        elif self._config.use_topic and self._topic.is_stale(latch.last_sample_clock_ns or 0):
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
        elif self._joints is not None and self._joints.limited:
            level = 'warn'
            message = (
                f'joint command bounded (the joints {self._config.command.max_lead_m:g} m behind at the tool, '
                'or a joint at its velocity limit): the arm is not following; adaptation frozen'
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
            'bias_n': latch.bias_n,
            'safe_stop': int(latch.reason),
            'stale_ride_throughs': self.ride_throughs,
            'command_interface': self._config.command.interface,
            'lead_limited_commands': self._arm.lead_limited_count
            + (0 if self._joints is None else self._joints.lead_limited_count),
            'reference': 'topic' if self._config.use_topic else self._config.reference.type,
            'desired_wrench_messages': self._topic.accepted,
            'desired_wrench_stale_events': self._topic.stale_events,
            'sample_rate_measured_hz': self._rate.measured_hz,
        }
        if self._joints is not None:
            values['velocity_limited_commands'] = self._joints.velocity_limited_count
            values['manipulability'] = self._joints.manipulability
        return Status(level, message, values)
