"""The law's velocity as every joint of an arm's command (pure): the ``joint_*`` interfaces.

The force axis is fixed in the sensor frame, which turns with the tool; each sample the chain's
forward kinematics (force_control.core.chain, pinocchio) carries it to the base,
``a = R_base_sensor(q) a_sensor``, and the law's velocity ``v`` (press_direction applied, as the
1-D velocity interface sends it) becomes a twist of the sensor frame in the base frame whose
other five components hold the pose the loop started from (p0, R0):

    linear  = v a + k_hold (e - (e . a) a),   e = p0 - p
    angular = k_hold log(R0 R^T)

``k_hold`` is ``arm.hold_gain_per_s``: a small gain (1/s), far below the joint servos'
bandwidth, that only undoes drift off the axis. With a target streamed (force_control.core.motion:
its pose p_t, R_t and twist v_t, w_t, in the base frame), the five components follow it instead,
at ``motion.gain_per_s`` with its twist fed forward, the axis's part of both dropped:

    linear  = v a + k_m (e - (e . a) a) + (v_t - (v_t . a) a),   e = p_t - p
    angular = k_m log(R_t R^T) + w_t

with the off-axis part of ``linear`` (the hold's too) scaled down to ``motion.max_speed_m_per_s``
when it is faster; when the target goes stale the tool holds the pose it has then, at k_hold. The tool farther
than ``motion.max_deviation_m`` from the target off the axis is a *fault* (below), as UR's
force mode's deviation limits are: a target that jumped, a path the arm cannot follow, the
tool caught on the part.

The twist becomes joint velocities by damped least squares,
``qd = J^T (J J^T + lambda^2 I)^-1 twist`` (``arm.damping_m``), scaled down as a whole if a
joint would pass its velocity limit (the URDF's), which keeps the tool's direction.
Then, by interface:

* ``twist`` with ``twist.follow_targets`` (MoveIt Servo): the twist itself, before the damped
  least squares (Servo does the inverse kinematics), in the base frame or turned into the
  sensor frame (``twist.frame_id``); the faults and the off-axis speed bound as below.
* ``joint_velocities``: qd (rad/s), one per joint (ros2_control's forward velocity controller).
* ``joint_positions``: ``q_ref_n = q_ref_n-1 + qd_n-1 (t_n - t_n-1 - T) + qd_n T`` from the
  measured joints when the loop starts or resumes (ros2_control's forward position controller),
  over the samples' stamps as the 1-D position interface is (force_control.core.command), with the 1-D position
  interface's lead bound on the tool: when the reference's lead over the measured joints moves
  the tool more than ``position.max_lead_m`` (to first order, ``|J_linear (q_ref - q)|``), it is
  pulled back along itself to the bound, and the caller freezes the adaptation for the next
  sample, as for the 1-D position interface.

A command scaled down to the velocity limits is also *limited* (the arm does not do what the law
asks: the adaptation freezes). A pose whose manipulability ``sqrt(det(J J^T))`` is below
``arm.min_manipulability``, or a joint within ``arm.joint_limit_margin_rad`` of a position limit,
is a *fault*: the caller latches the safe stop with its reason, which holds the measured joint
positions (``joint_positions``) or sends zero joint velocities. At a fault the arm is not moved
further into it: the check runs before the command is made.

The per-sample maths after pinocchio's forward kinematics is one numba kernel
(``joint_command_step``), as the 1-D interfaces' is: numpy's calls on 6-vectors cost a
microsecond each, and a sample makes thirty of them.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from force_control.core.chain import Chain, ChainError
from force_control.core.command import JOINT_INTERFACES
from force_control.core.jit import kernel
from force_control.core.motion import Target
from force_control.core.normal import in_sensor_frame
from force_control.core.safety import StopReason

FloatArray = npt.NDArray[np.float64]

# What the kinematics can command: the joints, or (twist.follow_targets) the sensor frame's twist.
KINEMATIC_INTERFACES = (*JOINT_INTERFACES, 'twist')
# Six components to control (one along the axis, five held): fewer joints cannot.
MIN_JOINTS = 6


@dataclass(frozen=True)
class JointSpaceParams:
    """How the joint interfaces map the law's velocity to the joints (see the module docstring).

    No defaults and no checks here: the outer_force_controller table (force_control.params)
    holds each one's default and bounds."""

    base_frame: str  # the URDF frame the chain starts from (the arm's fixed base)
    hold_gain_per_s: float  # k_hold: how fast the other five components return to the start pose
    motion_gain_per_s: float  # k_m: how fast they close on a streamed target
    target_timeout_ns: int  # a target older than this is none: the tool holds where it is
    max_deviation_m: float  # the tool farther than this from its target, off the axis: a safe stop (0: none)
    max_speed_m_per_s: float  # the tool's speed off the axis, at most (a target twist faster is refused)
    contact_lost_ns: int  # out of contact this long while moving, the motion holds (0: never waits)
    damping_m: float  # lambda of the damped least squares
    min_manipulability: float  # below it the pose is near a singularity: a safe stop
    joint_limit_margin_rad: float  # a joint this close to a position limit is at it: a safe stop


@dataclass(frozen=True)
class Fault:
    """Why the arm must stop: the safe-stop reason and what was found."""

    reason: StopReason
    detail: str


# The parameter vector of the kernel.
P_DAMPING_SQ, P_MIN_MANIPULABILITY, P_MAX_LEAD, P_PERIOD, P_POSITIONS, P_MAX_SPEED, P_TWIST = range(7)
N_PARAMS = 7
TWIST_NONE, TWIST_BASE, TWIST_SENSOR = 0.0, 1.0, 2.0  # P_TWIST: joints, or the twist in that frame
# Its state vector.
S_RUNNING = 0  # 1 once the position reference has started from the measured joints
S_MANIPULABILITY = 1  # at the last step
S_JOINT = 2  # the joint found at its limit (an index), by the last step
S_DEVIATION = 3  # the tool's distance from its target off the axis, by the last step (m)
N_STATE = 4
# The kernel's answer: bits of what bounded the command, or a fault.
LIMITED_VELOCITY, LIMITED_LEAD = 1, 2
FAULT_JOINT_LIMIT, FAULT_SINGULAR, FAULT_DEVIATION = -1, -2, -3


@kernel
def joint_command_step(
    p: FloatArray,
    s: FloatArray,
    bounds: FloatArray,
    axis: FloatArray,
    jacobian: FloatArray,
    rotation: FloatArray,
    position: FloatArray,
    start: FloatArray,
    rotation_error: FloatArray,
    q: FloatArray,
    velocity: float,
    gain: float,
    feedforward: FloatArray,
    interval_s: float,
    max_deviation: float,
    reference: FloatArray,
    previous: FloatArray,
    out: FloatArray,
) -> int:
    """One sample's joint command into ``out`` (see the module docstring); the answer is a
    fault (< 0: nothing written) or the LIMITED_* bits of what bounded it.

    ``bounds`` rows: each joint's middle, half range less the margin, inverse velocity limit;
    ``axis``: the force axis in the sensor frame; ``jacobian``, ``rotation``, ``position``: the
    chain's at ``q``; ``start``: the position to hold or go to; ``rotation_error``: the rotation
    vector to its orientation; ``gain``: how fast the five components close on it (1/s);
    ``feedforward``: the target's twist (linear, angular; its part along the axis dropped);
    ``interval_s``: the time since the sample before (s); ``max_deviation``: the tool farther
    than this from ``start`` off the axis is a fault (m; 0: never);
    ``reference``: the position reference and ``previous`` the joint rates of the last command
    (both updated): the reference moves on at ``previous`` until now, then at the new rates for
    the coming period.
    """
    direction = rotation @ axis
    offset = start - position
    off_offset = offset - (offset @ direction) * direction
    s[S_DEVIATION] = math.sqrt(off_offset @ off_offset)
    if max_deviation > 0.0 and s[S_DEVIATION] > max_deviation:
        return FAULT_DEVIATION
    n = q.shape[0]
    for i in range(n):
        if abs(q[i] - bounds[0, i]) >= bounds[1, i]:
            s[S_JOINT] = i
            return FAULT_JOINT_LIMIT
    jjt = jacobian @ jacobian.T
    s[S_MANIPULABILITY] = math.sqrt(max(np.linalg.det(jjt), 0.0))
    if s[S_MANIPULABILITY] < p[P_MIN_MANIPULABILITY]:
        return FAULT_SINGULAR
    # Off the axis: the gain on the offset and the target's velocity, less their part along it.
    off_axis = gain * offset + feedforward[:3]
    off_axis -= (off_axis @ direction) * direction
    speed = math.sqrt(off_axis @ off_axis)
    if speed > p[P_MAX_SPEED]:
        off_axis *= p[P_MAX_SPEED] / speed
    twist = np.empty(6)
    for k in range(3):
        twist[k] = velocity * direction[k] + off_axis[k]
        twist[3 + k] = gain * rotation_error[k] + feedforward[3 + k]
    if p[P_TWIST] > 0.5:
        # The twist itself (MoveIt Servo): in the base frame, or turned into the sensor frame.
        if p[P_TWIST] > 1.5:
            in_sensor_frame(rotation, twist[:3], out[:3])
            in_sensor_frame(rotation, twist[3:], out[3:])
        else:
            out[:] = twist
        return 0
    for k in range(6):
        jjt[k, k] += p[P_DAMPING_SQ]
    rates = jacobian.T @ np.linalg.solve(jjt, twist)
    answer = 0
    over = 0.0
    for i in range(n):
        over = max(over, abs(rates[i]) * bounds[2, i])
    if over > 1.0:
        rates /= over
        answer |= LIMITED_VELOCITY
    if p[P_POSITIONS] < 0.5:
        out[:] = rates
        return answer
    if s[S_RUNNING] < 0.5:
        reference[:] = q
        previous[:] = rates
        s[S_RUNNING] = 1.0
    lead = reference + previous * (interval_s - p[P_PERIOD]) + rates * p[P_PERIOD] - q
    previous[:] = rates
    tool = jacobian[:3] @ lead
    moved = math.sqrt(tool @ tool)
    if moved > p[P_MAX_LEAD]:
        lead *= p[P_MAX_LEAD] / moved
        answer |= LIMITED_LEAD
    reference[:] = q + lead
    out[:] = reference
    return answer


class JointCommand:
    """One arm's joint-space command with its state; :meth:`step` once per answered sample."""

    def __init__(
        self,
        params: JointSpaceParams,
        chain: Chain,
        interface: str,
        force_axis: tuple[float, float, float],
        max_lead_m: float,
        period_s: float,
        twist_in_sensor_frame: bool = False,
    ) -> None:
        if interface not in KINEMATIC_INTERFACES:
            msg = f'command_interface {interface!r} is not one of {", ".join(KINEMATIC_INTERFACES)}'
            raise ChainError(msg)
        if chain.joints < MIN_JOINTS:
            msg = (
                f'the chain from {chain.base_frame!r} to {chain.tip_frame!r} has {chain.joints} joints '
                f'({", ".join(chain.joint_names)}); the joint interfaces hold five components of the '
                f"tool's pose and need at least {MIN_JOINTS}: use the 1-D position or velocity interface"
            )
            raise ChainError(msg)
        self.params = params
        self.chain = chain
        self.interface = interface
        self._positions = interface == 'joint_positions'
        self._twist = interface == 'twist'
        self._twist_in_sensor_frame = twist_in_sensor_frame
        n = 6 if self._twist else chain.joints  # the command's size
        self._p = np.zeros(N_PARAMS)
        self._p[P_DAMPING_SQ] = params.damping_m**2
        self._p[P_MIN_MANIPULABILITY] = params.min_manipulability
        self._p[P_MAX_LEAD] = max_lead_m
        self._p[P_PERIOD] = period_s
        self.period_s = period_s  # the nominal sample period: the interval when none is given
        self._p[P_POSITIONS] = 1.0 if self._positions else 0.0
        self._p[P_MAX_SPEED] = params.max_speed_m_per_s
        if self._twist:
            self._p[P_TWIST] = TWIST_SENSOR if twist_in_sensor_frame else TWIST_BASE
        self._s = np.zeros(N_STATE)
        self._s[S_MANIPULABILITY] = math.nan  # until a step computes it
        # A joint is at a limit when |q - middle| >= half range less the margin (an unbounded
        # joint's middle is 0 and its half range infinite).
        bounded = np.isfinite(chain.lower_rad) & np.isfinite(chain.upper_rad)
        self._bounds = np.array(
            [
                np.where(bounded, (chain.lower_rad + chain.upper_rad) / 2, 0.0),
                np.where(bounded, (chain.upper_rad - chain.lower_rad) / 2 - params.joint_limit_margin_rad, math.inf),
                1.0 / chain.velocity_limit,
            ]
        )
        # The force axis in the sensor frame: the configured one, or the surface's normal turned
        # into the sensor frame each sample (normal.tracking: force_control.core.normal).
        self.axis = np.array(force_axis, dtype=float)
        # The pose held with no target: where the loop started, or where the tool was when the
        # last target went stale.
        self._start: tuple[FloatArray, FloatArray] | None = None
        self._following = False  # the last step went toward a target
        self._no_feedforward = np.zeros(6)
        self._reference = np.zeros(chain.joints)
        self._previous_rates = np.zeros(chain.joints)
        self._out = np.zeros(n)
        self._held = np.zeros(n)
        self.fault: Fault | None = None  # found by the last step
        self.limited = False  # the last command was scaled to the velocity limits or lead-bounded
        self.lead_limited_count = 0
        self.velocity_limited_count = 0

    @property
    def joints(self) -> int:
        """The command's size: the chain's joints, or a twist's six components."""
        return self._out.size

    def warm_up(self) -> None:
        """Compile the kernel now, not on the first sample (as ControllerCore.warm_up): a spare
        command that stops at nothing steps once from the middle of the joints' ranges."""
        params = dataclasses.replace(self.params, min_manipulability=0.0, joint_limit_margin_rad=0.0)
        spare = JointCommand(params, self.chain, self.interface, tuple(self.axis), self._p[P_MAX_LEAD], self.period_s,
                             self._twist_in_sensor_frame)  # fmt: skip
        spare.step(0.0, np.where(np.isfinite(self._bounds[0]), self._bounds[0], 0.0), stopped=False)

    @property
    def manipulability(self) -> float:
        """sqrt(det(J J^T)) at the last step that computed it (NaN before one)."""
        return float(self._s[S_MANIPULABILITY])

    @property
    def held(self) -> FloatArray:
        """The safe stop's command: the joint positions measured when it latched, or zero velocities."""
        return self._held.copy()

    def restart(self) -> None:
        """Start afresh from the next measured joints: a new pose to hold, a new position reference."""
        self._start = None
        self._following = False
        self._s[S_RUNNING] = 0.0

    def hold(self, joints_rad: FloatArray) -> FloatArray:
        """Latch the safe stop's command from the measured joints (rad) and return it."""
        self._held = np.array(joints_rad, dtype=float) if self._positions else np.zeros(self.joints)
        self.restart()
        self.limited = False
        return self.held

    def exit_command(self, joints_rad: FloatArray) -> FloatArray | None:
        """The command to leave the arm with: the measured joints (positions; None if not finite), or zeros."""
        if not self._positions:
            return np.zeros(self.joints)
        q = np.asarray(joints_rad, dtype=float)
        return q.copy() if q.shape == (self.joints,) and np.isfinite(q).all() else None

    def _fault(self, code: int, q: FloatArray) -> Fault:
        chain, params = self.chain, self.params
        if code == FAULT_DEVIATION:
            return Fault(
                StopReason.DEVIATION,
                f'the tool {self._s[S_DEVIATION] * 1e3:.4g} mm from its target off the force axis, past '
                f'motion.max_deviation_m = {params.max_deviation_m:g} m',
            )
        if code == FAULT_JOINT_LIMIT:
            index = int(self._s[S_JOINT])
            limit = chain.lower_rad[index] if q[index] < self._bounds[0, index] else chain.upper_rad[index]
            return Fault(
                StopReason.JOINT_LIMIT,
                f'{chain.joint_names[index]} at {q[index]:.6g} rad, within arm.joint_limit_margin_rad = '
                f'{params.joint_limit_margin_rad:g} rad of its limit {limit:.6g} rad',
            )
        return Fault(
            StopReason.SINGULAR,
            f'manipulability {self._s[S_MANIPULABILITY]:.3g} below arm.min_manipulability = '
            f'{params.min_manipulability:g} at joints [{", ".join(f"{v:.4g}" for v in q)}] rad',
        )

    def step(
        self,
        velocity_m_per_s: float,
        joints_rad: FloatArray,
        stopped: bool,
        interval_s: float | None = None,
        target: Target | None = None,
    ) -> FloatArray:
        """The joints' command for the law's velocity along the force axis (m/s, +: pressing
        harder), from the measured joints (rad, the chain's order); while ``stopped``, the held one.
        ``interval_s``: the time since the sample before (s; None: the nominal period).
        ``target``: where the other five components go (force_control.core.motion), at
        ``arm.motion_gain_per_s`` with its twist fed forward; None: they hold the start pose, or the
        pose the tool had when the last target went away.

        Sets :attr:`fault` when the pose is one to stop at (the caller latches the stop, whose
        :meth:`hold` makes the command), :attr:`limited` when the command was bounded."""
        self.fault = None
        self.limited = False
        if stopped:
            return self.held
        chain = self.chain
        chain.update(joints_rad)
        if self._start is None or (self._following and target is None):
            self._start = (chain.position.copy(), chain.rotation.copy())
        self._following = target is not None
        if target is None:
            goal, orientation = self._start
            gain, feedforward = self.params.hold_gain_per_s, self._no_feedforward
        else:
            goal, orientation, gain = target.position_m, target.rotation, self.params.motion_gain_per_s
            feedforward = target.twist
        answer = joint_command_step(
            self._p,
            self._s,
            self._bounds,
            self.axis,
            chain.jacobian,
            chain.rotation,
            chain.position,
            goal,
            chain.rotation_error(orientation),
            joints_rad,
            float(velocity_m_per_s),
            float(gain),
            feedforward,
            self.period_s if interval_s is None else float(interval_s),
            0.0 if target is None else self.params.max_deviation_m,
            self._reference,
            self._previous_rates,
            self._out,
        )
        if answer < 0:
            self.fault = self._fault(answer, joints_rad)
            return self.held
        if answer:
            self.limited = True
            self.velocity_limited_count += answer & LIMITED_VELOCITY
            self.lead_limited_count += (answer & LIMITED_LEAD) // LIMITED_LEAD
        return self._out.copy()
