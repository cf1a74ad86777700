"""Where the tool should go in the five components the force law does not own (pure).

A task node streams a target pose of the sensor frame (the chain's tip) in the arm's base
frame, and optionally its velocity; :class:`MotionTarget` takes each, refuses what it cannot
use - a frame that is not the base frame, a number that is not finite, a quaternion of no
length, a position out of the arm's reach (farther from its first joint than its links end to
end: no pose of the arm gets there; a target in millimetres, say), a velocity above the
motion's speed limit (nothing moves toward it; the pose's own closing speed is limited in the
joint command) - counting each refusal by its reason, and gives
the joint command the newest target while it is fresh. With no target for ``timeout_ns`` the
tool holds where it is (the caller takes its pose then), and force control goes on: a task
node that dies must not leave the arm following the last velocity it streamed.

The force axis's component of the target is the law's: the joint command drops it (the
target's position along the axis, and its velocity along it), so a target anywhere above or
below the surface moves the tool only along it.

Units SI: m, m/s, rad/s; stamps and clocks in ns.
"""

from __future__ import annotations

import math
from collections import Counter
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

FloatArray = npt.NDArray[np.float64]

# Why a target or a target twist was refused (the counters' keys, said on /diagnostics).
NOT_FINITE = 'not_finite'
WRONG_FRAME = 'wrong_frame'
NO_ROTATION = 'zero_quaternion'
OUT_OF_REACH = 'out_of_reach'
TOO_FAST = 'too_fast'
_ZERO = np.zeros(3)
_ZERO.flags.writeable = False  # the still target's twist, shared


@dataclass(frozen=True)
class Target:
    """A target pose of the sensor frame in the base frame, with its velocity (zero if none came)."""

    position_m: FloatArray
    rotation: FloatArray  # 3 x 3, the frame's axes in the base frame
    linear_m_per_s: FloatArray
    angular_rad_per_s: FloatArray
    # Both, as the joint command's kernel takes them fed forward: made once, not per sample.
    twist: FloatArray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, 'twist', np.concatenate((self.linear_m_per_s, self.angular_rad_per_s)))


def rotation_of(x: float, y: float, z: float, w: float) -> FloatArray:
    """The rotation matrix of the quaternion (x, y, z, w) (normalised: a ROS quaternion need not be unit)."""
    n = math.sqrt(x * x + y * y + z * z + w * w)
    x, y, z, w = x / n, y / n, z / n, w / n
    # One flat list, reshaped: a nested one costs numpy three times as long (a target per message).
    return np.array(
        [
            1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w),
            2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w),
            2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y),
        ]
    ).reshape(3, 3)  # fmt: skip


def quaternion_of(r: FloatArray) -> tuple[float, float, float, float]:
    """The unit quaternion (x, y, z, w) of the rotation matrix ``r`` (w >= 0)."""
    w = math.sqrt(max(0.0, 1 + r[0, 0] + r[1, 1] + r[2, 2])) / 2
    x = math.copysign(math.sqrt(max(0.0, 1 + r[0, 0] - r[1, 1] - r[2, 2])) / 2, r[2, 1] - r[1, 2])
    y = math.copysign(math.sqrt(max(0.0, 1 - r[0, 0] + r[1, 1] - r[2, 2])) / 2, r[0, 2] - r[2, 0])
    z = math.copysign(math.sqrt(max(0.0, 1 - r[0, 0] - r[1, 1] + r[2, 2])) / 2, r[1, 0] - r[0, 1])
    return (x, y, z, w)


class MotionTarget:
    """The newest accepted target and twist; :meth:`current` gives it while fresh."""

    def __init__(
        self,
        timeout_ns: int,
        base_frame: str,
        max_speed_m_per_s: float = math.inf,
        reach: tuple[FloatArray, float] | None = None,
    ) -> None:
        self.timeout_ns = timeout_ns  # a target older than this is no target: the tool holds where it is
        self.base_frame = base_frame
        self.max_speed_m_per_s = max_speed_m_per_s  # a target twist faster than this is refused
        # The arm's first joint (base frame, as math.dist takes it fast) and its reach from there
        # (m); None: unchecked.
        self._reach = None if reach is None else (tuple(float(v) for v in reach[0]), float(reach[1]))
        self.refused: Counter[str] = Counter()
        self.accepted = 0
        self._pose: tuple[int, FloatArray, FloatArray] | None = None  # arrival (ns), position, rotation
        self._twist: tuple[int, FloatArray, FloatArray] | None = None  # arrival (ns), linear, angular
        # What current() gives, made once per take (it is asked every sample): with the twist, without.
        self._moving: Target | None = None
        self._still: Target | None = None
        self.last_reason = ''  # of the last refusal: one of the counters' keys
        self.last_refusal = ''  # its words

    def _refuse(self, reason: str, said: str) -> str:
        self.refused[reason] += 1
        self.last_reason, self.last_refusal = reason, said
        return said

    def _frame(self, what: str, frame: str) -> str | None:
        if frame == self.base_frame:
            return None
        return self._refuse(
            WRONG_FRAME,
            f'refused a {what} in frame {frame!r}: targets are taken in the base frame {self.base_frame!r}',
        )

    def take_pose(
        self,
        now_ns: int,
        frame: str,
        position: tuple[float, float, float],
        quaternion: tuple[float, float, float, float],
    ) -> str | None:
        """Take a target pose (position, quaternion x y z w) arriving at ``now_ns``; None, or why it was refused."""
        refused = self._frame('target pose', frame)
        if refused is not None:
            return refused
        values = (*position, *quaternion)
        if not all(map(math.isfinite, values)):
            return self._refuse(NOT_FINITE, f'refused a target pose that is not finite: {list(values)!r}')
        if math.hypot(*quaternion) < 1e-6:
            return self._refuse(NO_ROTATION, 'refused a target pose whose quaternion is zero: it is no orientation')
        if self._reach is not None:
            centre, reach = self._reach
            distance = math.dist(position, centre)
            if distance > reach:
                return self._refuse(
                    OUT_OF_REACH,
                    f'refused a target pose at [{", ".join(f"{v:.4g}" for v in position)}] m: {distance:.4g} m '
                    f"from the arm's first joint, beyond its reach of {reach:.4g} m (its links end to end)",
                )
        self._pose = (now_ns, np.array(position, dtype=float), rotation_of(*quaternion))
        self.accepted += 1
        self._made()
        return None

    def take_twist(
        self, now_ns: int, frame: str, linear: tuple[float, float, float], angular: tuple[float, float, float]
    ) -> str | None:
        """Take the target's velocity (linear m/s, angular rad/s, in the base frame); None, or why it was refused."""
        refused = self._frame('target twist', frame)
        if refused is not None:
            return refused
        if not all(map(math.isfinite, (*linear, *angular))):
            return self._refuse(NOT_FINITE, f'refused a target twist that is not finite: {[*linear, *angular]!r}')
        speed = math.hypot(*linear)
        if speed > self.max_speed_m_per_s:
            return self._refuse(
                TOO_FAST,
                f'refused a target twist of {speed:.4g} m/s: above motion.max_speed_m_per_s = '
                f'{self.max_speed_m_per_s:g} m/s',
            )
        self._twist = (now_ns, np.array(linear, dtype=float), np.array(angular, dtype=float))
        self._made(pose=False)
        return None

    def _made(self, pose: bool = True) -> None:
        """The targets current() gives, after a new pose (both) or a new twist (the moving one)."""
        if self._pose is None:
            return
        _, position, rotation = self._pose
        if pose:
            self._still = Target(position, rotation, _ZERO, _ZERO)
        self._moving = self._still if self._twist is None else Target(position, rotation, *self._twist[1:])

    def current(self, now_ns: int) -> Target | None:
        """The newest target if it arrived within the timeout (its twist too, if fresh; else zero), else None."""
        timeout = self.timeout_ns
        if self._pose is None or now_ns - self._pose[0] > timeout:
            return None
        fresh = self._twist is not None and now_ns - self._twist[0] <= timeout
        return self._moving if fresh else self._still

    def forget(self) -> None:
        """Drop the target (a stop, a restart): the tool holds until a new one comes."""
        self._pose = None
        self._twist = None
        self._moving = self._still = None


class ContactGate:
    """The motion goes on only in contact: a target is followed while the law is in contact, and
    through a loss of contact shorter than ``lost_ns`` (a bump, a sample's dip); a longer loss
    stops the motion - the tool holds where it is while the law approaches along the axis again
    (its contact-detect switching) - and it goes on once the law is in contact again. Before the
    first contact the tool holds too: a path starts on the surface. ``lost_ns`` 0: the motion
    never waits for contact (a move in free space)."""

    def __init__(self, lost_ns: int) -> None:
        self.lost_ns = lost_ns
        self.losses = 0  # contacts lost while moving, that stopped the motion
        self.waiting = False  # the last sample's target was held back
        self._out_since_ns: int | None = None  # when the law left contact while moving
        self._moving = False  # the last sample followed a target in contact (or within a short loss)

    def gate(self, target: Target | None, in_contact: bool, clock_ns: int) -> tuple[Target | None, str | None]:
        """The target to follow now (None: hold), and what to say of a change, if one came."""
        if target is None or self.lost_ns <= 0:
            self._out_since_ns, self._moving, self.waiting = None, target is not None, False
            return target, None
        said = None
        if in_contact:
            self._out_since_ns = None
            if self.waiting and self.losses:
                said = 'in contact again: the motion goes on toward its target'
            self._moving, self.waiting = True, False
            return target, said
        if self._out_since_ns is None:
            self._out_since_ns = clock_ns
        if self._moving and clock_ns - self._out_since_ns < self.lost_ns:
            return target, None
        if self._moving:
            self.losses += 1
            said = (
                f'contact lost while moving (below the contact threshold for {self.lost_ns / 1e6:g} ms, '
                'motion.contact_lost_ms): the motion holds where the tool is while the law approaches '
                'along the axis, and goes on once in contact again'
            )
        self._moving, self.waiting = False, True
        return None, said
