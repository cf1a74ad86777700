"""What the arm is sent (pure): the law's velocity as a joint velocity, a joint position or a twist.

The law's convention is one coordinate x along the force axis with +x pressing harder; an
arm's joint or Cartesian axis may point either way, so ``press_direction`` (+1 or -1) is the
sign of the arm's motion that increases the contact force: the arm's velocity is
``v = press_direction * xd_dot``. Then, by ``interface``:

* ``velocity``: v itself, a joint velocity (ros2_control JointGroupVelocityController).
* ``twist``: v along a unit axis of a Cartesian frame (MoveIt Servo, a Cartesian velocity
  controller); the node writes the six components, this module only the speed.
* ``joint_positions``, ``joint_velocities``: v as for ``velocity``, the speed of the sensor frame
  along the force axis, which force_control.core.joint_command turns into every joint's command.
* ``position``: a joint position reference x_ref for a position-controlled joint (ros2_control
  forward position controller). It integrates the commanded velocities over the samples' stamps
  from the measured joint position when the loop starts or resumes, ``x_ref_n = x_ref_n-1 +
  v_n-1 (t_n - t_n-1 - T) + v_n T`` (T the nominal period): the last command's velocity held
  until now, this one's for the coming period, so that the servo, holding x_ref_n over it, moves
  at the law's velocity. The reference is continuous in time across a sample that came late or
  never (an arm that continued the last command's path meets the next one where it is; a
  reference that moved one period a sample fell behind by the gap, one that moved the gap at
  the new velocity jumped by the change times the gap), and a ``sample_rate_hz`` other than the
  arm's rescales nothing. It never
  leads the measured position by more than ``max_lead_m``: a stalled or blocked arm would
  otherwise wind the reference up into a large step. A reference pulled back to the bound is
  *lead-limited*: the arm is not doing what the law commands, so the caller freezes the
  adaptation for the next sample (the error it shows is not evidence of the compliance) and
  counts it. While the safe stop is latched the reference holds the position measured when it
  latched; the loop resumes from the measured position.

The per-sample maths is one numba kernel (``command_step``) over float64 vectors, called by
``ArmCommand`` in the controller core and, unchanged, by the offline simulator's compiled loop.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

from force_control.core.jit import kernel
from force_control.core.vector import CHOICES, pack, slots
from force_control.errors import ParamsError

FloatArray = npt.NDArray[np.float64]

# The 1-D interfaces, then the joint interfaces of an N-joint arm (force_control.core.joint_command),
# for which this module makes the velocity along the force axis (as for ``velocity``).
COMMAND_INTERFACES = ('velocity', 'position', 'twist', 'joint_positions', 'joint_velocities')
# The interfaces that command every joint (force_control.core.joint_command).
JOINT_INTERFACES = ('joint_positions', 'joint_velocities')
VELOCITY, POSITION, TWIST = 0, 1, 2

# Layout of the float64 state vector (position interface).
S_REFERENCE = 0  # x_ref of the last command (m)
S_RUNNING = 1  # 1 once the reference has started from a measured position
S_HOLDING = 2  # 1 while the safe stop holds S_HOLD
S_HOLD = 3  # the position the safe stop holds (m)
S_LIMITED = 4  # 1 if the last command was pulled back to the lead bound
S_LIMITED_COUNT = 5  # lead-limited commands since construction
S_MEASURED = 6  # the measured position of the last call (m)
S_VELOCITY = 7  # the velocity of the last command (m/s)
N_STATE = 8

# How far from 1 a configured axis's norm may be (it is normalised): typed-in cosines.
AXIS_NORM_TOLERANCE = 1e-3


def unit_axis(name: str, values: tuple[float, ...] | list[float]) -> tuple[float, float, float]:
    """``values`` as a unit 3-vector, or ParamsError naming the parameter and what is accepted.

    A norm within AXIS_NORM_TOLERANCE of 1 is normalised exactly; anything else is refused
    rather than guessed at (a typo of a component would silently scale every force).
    """
    if len(values) != 3 or not all(math.isfinite(v) for v in values):
        msg = f'{name} = {list(values)!r} is not a 3-vector of finite numbers; accepted: a unit vector [x, y, z]'
        raise ParamsError(msg)
    norm = math.sqrt(sum(v * v for v in values))
    if abs(norm - 1.0) > AXIS_NORM_TOLERANCE:
        msg = (
            f'{name} = {list(values)!r} has norm {norm:.6g}; accepted: a unit vector [x, y, z] '
            f'(norm within {AXIS_NORM_TOLERANCE:g} of 1)'
        )
        raise ParamsError(msg)
    x, y, z = (float(v) / norm for v in values)
    return (x, y, z)


def project(axis: tuple[float, float, float], vector: tuple[float, float, float]) -> float:
    """The component of ``vector`` along the unit ``axis``.

    Components the axis does not weigh are skipped, not multiplied by zero: along +z a
    non-finite force.x does not make the reading non-finite (today's behaviour, force.z).
    """
    total = 0.0
    for a, v in zip(axis, vector, strict=True):
        if a != 0.0:
            total += a * v
    return total


@dataclass(frozen=True)
class CommandParams:
    """How the law's velocity is sent to the arm (see the module docstring; SI units).

    No defaults and no checks here: the outer_force_controller table (force_control.params)
    holds each one's default and bounds, and force_control.config its cross checks.
    """

    interface: str = field(metadata={CHOICES: COMMAND_INTERFACES})
    press_direction: int
    max_lead_m: float
    twist_axis: tuple[float, float, float]
    twist_frame_id: str  # the frame the twist is in (its header's frame_id)
    twist_follows: bool  # twist: the whole twist from the arm's kinematics (twist.follow_targets)

    @property
    def kinematic(self) -> bool:
        """The command is made from the arm's kinematics (URDF, joint states): a joint interface,
        or the twist interface following targets."""
        return self.interface in JOINT_INTERFACES or (self.interface == 'twist' and self.twist_follows)

    def to_array(self, period_s: float) -> FloatArray:
        """The parameter vector in the kernel's layout; ``period_s`` the nominal sample period (s)."""
        p = pack(self, N_PARAMS)
        p[P_PERIOD] = period_s
        return p


# The slots of the parameter vector: one per scalar field, in order (force_control.core.vector),
# then the nominal sample period.
_SLOT = slots(CommandParams)
P_INTERFACE = _SLOT['interface']
P_DIRECTION = _SLOT['press_direction']
P_MAX_LEAD = _SLOT['max_lead_m']
P_PERIOD = len(_SLOT)
N_PARAMS = P_PERIOD + 1


def initial_state() -> FloatArray:
    """The state before the first sample: not running, nothing held."""
    return np.zeros(N_STATE)


@kernel
def command_step(
    p: FloatArray, s: FloatArray, velocity_m_per_s: float, measured_m: float, stopped: bool, interval_s: float
) -> float:
    """The arm's command for one sample: m/s (velocity, twist speed) or m (position).

    ``velocity_m_per_s``: the law's xd_dot (or the retraction's speed); ``measured_m``: the
    joint position now (position interface only); ``stopped``: the safe stop is latched;
    ``interval_s``: the time since the sample before (s), over which the reference moves.
    """
    velocity = p[P_DIRECTION] * velocity_m_per_s
    s[S_MEASURED] = measured_m
    if p[P_INTERFACE] != POSITION:
        s[S_LIMITED] = 0.0
        return 0.0 if stopped else velocity
    if stopped:
        if s[S_HOLDING] < 0.5:
            s[S_HOLD] = measured_m
            s[S_HOLDING] = 1.0
        s[S_RUNNING] = 0.0
        s[S_LIMITED] = 0.0
        return float(s[S_HOLD])
    s[S_HOLDING] = 0.0
    if s[S_RUNNING] < 0.5:
        s[S_REFERENCE] = measured_m
        s[S_RUNNING] = 1.0
        s[S_VELOCITY] = velocity
    # The last command held its velocity until now; this one's holds for the coming period.
    reference = s[S_REFERENCE] + s[S_VELOCITY] * (interval_s - p[P_PERIOD]) + velocity * p[P_PERIOD]
    s[S_VELOCITY] = velocity
    bound = p[P_MAX_LEAD]
    limited = False
    if reference > measured_m + bound:
        reference = measured_m + bound
        limited = True
    elif reference < measured_m - bound:
        reference = measured_m - bound
        limited = True
    s[S_REFERENCE] = reference
    s[S_LIMITED] = 1.0 if limited else 0.0
    if limited:
        s[S_LIMITED_COUNT] += 1.0
    return float(reference)


class ArmCommand:
    """One arm's command interface with its state; :meth:`step` once per answered sample."""

    def __init__(self, params: CommandParams, period_s: float) -> None:
        self.params = params
        self.period_s = period_s  # the nominal sample period: the interval when none is given
        self._p = params.to_array(period_s)
        self._s = initial_state()

    def restart(self) -> None:
        """Start the position reference afresh from the next measured position (the loop resumes)."""
        self._s[S_RUNNING] = 0.0

    def step(self, velocity_m_per_s: float, measured_m: float, stopped: bool, interval_s: float | None = None) -> float:
        """The command for the law's velocity (see :func:`command_step`); ``interval_s``: the
        time since the sample before (s; None: the nominal period)."""
        interval = self.period_s if interval_s is None else interval_s
        return float(
            command_step(self._p, self._s, float(velocity_m_per_s), float(measured_m), bool(stopped), interval)
        )

    @property
    def lead_limited(self) -> bool:
        """The last command was pulled back to ``max_lead_m`` (position interface)."""
        return bool(self._s[S_LIMITED] > 0.5)

    @property
    def lead_limited_count(self) -> int:
        """Commands pulled back to ``max_lead_m`` so far."""
        return int(self._s[S_LIMITED_COUNT])

    @property
    def reference_m(self) -> float:
        """The position interface's last reference (m; NaN before the first, or on another interface)."""
        if self.params.interface != 'position' or (self._s[S_RUNNING] < 0.5 and self._s[S_HOLDING] < 0.5):
            return math.nan
        return float(self._s[S_HOLD] if self._s[S_HOLDING] > 0.5 else self._s[S_REFERENCE])
