"""What the simulated arm takes (pure): a command message of its interface, checked and decoded.

``joint_positions`` and ``joint_velocities``: a std_msgs/Float64MultiArray of one finite value
per joint, in the URDF's order (rad, rad/s), as ros2_control's forward command controllers
take; ``twist``: a geometry_msgs/TwistStamped of tool0, in the base frame or in tool0 itself
(turned into the base frame with tool0's pose at the sample), as MoveIt Servo takes. A
command of another size, not finite, in another frame, or past a joint's limit (a position
outside the URDF's range, a velocity above its limit) is rejected with a reason and moves
nothing: the arm keeps the command it holds. Which sample a command answers is said as for the
stage (sim_stage.servo_input): an array's label carries the sample echo, a twist's stamp is the
sample's.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, NamedTuple

import numpy as np
import numpy.typing as npt

from force_control import layouts
from force_control.ros.stream_read import CommandReader, StampedVectorsReader
from force_control.ros.wire import WireError
from sim_stage.servo_input import Rejected

if TYPE_CHECKING:
    from sim_stage.arm.arm import Arm

FloatArray = npt.NDArray[np.float64]
UNITS = {'joint_positions': 'rad', 'joint_velocities': 'rad/s'}


class ArmCommand(NamedTuple):  # one per command message: a tuple's construction, not a dataclass's
    """A command the arm takes: one value per joint (or the twist's six, base frame), and the sample it answers."""

    values: FloatArray
    echo: int | None
    labelled: bool


@dataclass(frozen=True)
class ArmCommandInput:
    """The arm's command interface: which message, its size, and the frames a twist may be in."""

    interface: str
    joints: int
    base_frame: str
    flange_frame: str
    # Each joint's name and limits (rad, rad/s), in the URDF's order; none given: not checked.
    names: tuple[str, ...] = ()
    lower_rad: tuple[float, ...] = ()
    upper_rad: tuple[float, ...] = ()
    velocity_limit_rad_per_s: tuple[float, ...] = ()
    _arrays: CommandReader = field(default_factory=CommandReader, compare=False, repr=False)
    _twists: StampedVectorsReader = field(
        default_factory=lambda: StampedVectorsReader(layouts.TWIST_STAMPED), compare=False, repr=False
    )

    @classmethod
    def of(cls, arm: Arm, base_frame: str, flange_frame: str) -> ArmCommandInput:
        """What ``arm`` takes: its interface, its joints and their limits."""
        return cls(
            arm.config.interface,
            len(arm.joints),
            base_frame,
            flange_frame,
            arm.joints,
            tuple(arm.lower_rad),
            tuple(arm.upper_rad),
            tuple(arm.velocity_limit_rad_per_s),
        )

    def decode(self, data: bytes, flange_rotation: Callable[[], FloatArray]) -> ArmCommand:
        """The command in ``data`` (CDR bytes), or :class:`Rejected`; ``flange_rotation()``: tool0
        in the base now (called only for a twist in tool0)."""
        if self.interface == 'twist':
            return self._twist(data, flange_rotation)
        try:
            values, echo, labelled = self._arrays.read(data)
        except WireError as exc:
            raise Rejected('malformed', f'ignored a {self.interface} command: {exc}') from None
        if len(values) != self.joints:
            raise Rejected(
                'size',
                f'ignored a {self.interface} command with {len(values)} elements: expected {self.joints}, '
                f'one per joint ({UNITS[self.interface]})',
            )
        if not all(map(math.isfinite, values)):
            raise Rejected(
                'non-finite',
                f'ignored a {self.interface} command of {list(values)} {UNITS[self.interface]}: expected finite values',
            )
        self._check_limits(values)
        return ArmCommand(np.array(values), echo, labelled)

    def _check_limits(self, values: tuple[float, ...]) -> None:
        what = f'{self.interface} command'
        if self.interface == 'joint_positions':
            for name, value, low, high in zip(self.names, values, self.lower_rad, self.upper_rad, strict=False):
                if not low <= value <= high:
                    raise Rejected(
                        'limit',
                        f'ignored a {what}: {name} = {value:.6g} rad is outside its limits [{low:g}, {high:g}] rad',
                    )
        else:
            for name, value, limit in zip(self.names, values, self.velocity_limit_rad_per_s, strict=False):
                if abs(value) > limit:
                    raise Rejected(
                        'limit',
                        f'ignored a {what}: {name} = {value:.6g} rad/s is above its velocity limit {limit:g} rad/s',
                    )

    def _twist(self, data: bytes, flange_rotation: Callable[[], FloatArray]) -> ArmCommand:
        try:
            twist = self._twists.read(data)
        except WireError as exc:
            raise Rejected('malformed', f'ignored a twist: {exc}') from None
        if twist.frame_id not in (self.base_frame, self.flange_frame):
            raise Rejected(
                'frame',
                f'ignored a twist in frame {twist.frame_id!r}: expected {self.base_frame!r} or {self.flange_frame!r}',
            )
        components = np.array([*twist.linear, *twist.angular], dtype=float)
        if not all(math.isfinite(c) for c in components):
            raise Rejected('non-finite', f'ignored a twist with a non-finite component: {list(components)}')
        if twist.frame_id == self.flange_frame:
            components = flange_to_base(components, flange_rotation())
        return ArmCommand(components, twist.stamp_ns, True)


def flange_to_base(twist: FloatArray, flange_rotation: FloatArray) -> FloatArray:
    """A twist of tool0 given in tool0 (linear, angular) in the base frame; ``flange_rotation``: tool0 in the base."""
    return np.concatenate([flange_rotation @ twist[:3], flange_rotation @ twist[3:]])
