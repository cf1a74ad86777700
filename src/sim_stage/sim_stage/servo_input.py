"""What the stage's servo takes (pure): a command message of its interface, checked and decoded.

``servo_interface`` says which message the simulated servo takes, as a real arm's controller
would: ``velocity`` and ``position`` a std_msgs/Float64MultiArray of one element (m/s or m, a
ros2_control forward command controller of one joint), ``twist`` a geometry_msgs/TwistStamped
in ``twist.frame_id`` whose linear velocity lies along ``twist.axis`` (MoveIt Servo's input, of
which a one-axis stage can follow only that component). A command that is not such a message,
has another size, is not finite, is in another frame or moves off the axis is rejected with a
reason and changes nothing.

Which sample a command answers: an array's label carries the sample echo
(force_control.protocol); a labelled array without one (the controller's safe stop) answers
none. A twist answers the sample its header stamp names; one stamped at no sample's time
answers none (the controller stamps its safe stop 1 ns after the last sample).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import NamedTuple

from force_control import layouts
from force_control.core.command import project
from force_control.ros.stream_read import CommandReader, StampedVectorsReader
from force_control.ros.wire import WireError

SERVO_INTERFACES = ('velocity', 'position', 'twist')
UNITS = {'velocity': 'm/s', 'position': 'm', 'twist': 'm/s'}
# Off-axis motion a one-axis stage ignores as rounding: relative to the axial speed, and absolute.
OFF_AXIS_RELATIVE = 1e-9
OFF_AXIS_ABSOLUTE_M_PER_S = 1e-12


class Rejected(Exception):  # noqa: N818 - a verdict, not a failure of this module
    """A command the servo does not take: ``kind`` (for throttling) and the reason."""

    def __init__(self, kind: str, reason: str) -> None:
        super().__init__(reason)
        self.kind = kind
        self.reason = reason


class Command(NamedTuple):  # one per command message: a tuple, not a frozen dataclass
    """A command the servo takes: its value (m/s or m), and the sample it answers.

    ``echo``: the answered sample's stamp (ns). None with ``labelled`` true: it answers no
    sample (set what the servo holds); None unlabelled: the array had no label at all.
    """

    value: float
    echo: int | None
    labelled: bool


@dataclass(frozen=True)
class ServoInput:
    """The stage's command interface: which message, and for a twist, its frame and axis."""

    interface: str  # the three from sim_stage's rows (servo_interface, twist.frame_id, twist.axis)
    twist_frame_id: str
    twist_axis: tuple[float, float, float]
    # The command stream's readers (force_control.ros.stream_read): fast while its layout holds.
    _arrays: CommandReader = field(default_factory=CommandReader, compare=False, repr=False)
    _twists: StampedVectorsReader = field(
        default_factory=lambda: StampedVectorsReader(layouts.TWIST_STAMPED), compare=False, repr=False
    )

    def decode(self, data: bytes) -> Command:
        """The command in ``data`` (CDR bytes), or :class:`Rejected`."""
        if self.interface == 'twist':
            return self._twist(data)
        return self._array(data)

    def _array(self, data: bytes) -> Command:
        try:
            values, echo, labelled = self._arrays.read(data)
        except WireError as exc:
            raise Rejected('malformed', f'ignored a {self.interface} command: {exc}') from None
        if len(values) != 1:
            raise Rejected(
                'size',
                f'ignored a {self.interface} command with {len(values)} elements {list(values)[:3]}: '
                f'expected one ({UNITS[self.interface]})',
            )
        if not math.isfinite(values[0]):
            raise Rejected(
                'non-finite',
                f'ignored a {self.interface} command of {values[0]} {UNITS[self.interface]}: expected a finite value',
            )
        return Command(values[0], echo, labelled)

    def _twist(self, data: bytes) -> Command:
        try:
            twist = self._twists.read(data)
        except WireError as exc:
            raise Rejected('malformed', f'ignored a twist: {exc}') from None
        if twist.frame_id != self.twist_frame_id:
            raise Rejected(
                'frame',
                f'ignored a twist in frame {twist.frame_id!r}: expected {self.twist_frame_id!r} (twist.frame_id)',
            )
        components = (*twist.linear, *twist.angular)
        if not all(math.isfinite(c) for c in components):
            raise Rejected('non-finite', f'ignored a twist with a non-finite component: {list(components)}')
        speed = project(self.twist_axis, twist.linear)
        off_axis = math.dist(twist.linear, tuple(a * speed for a in self.twist_axis))
        turning = math.hypot(*twist.angular)
        if max(off_axis, turning) > OFF_AXIS_ABSOLUTE_M_PER_S + OFF_AXIS_RELATIVE * abs(speed):
            raise Rejected(
                'off-axis',
                f'ignored a twist of linear {list(twist.linear)} m/s, angular {list(twist.angular)} rad/s: '
                f'this stage moves along {list(self.twist_axis)} (twist.axis) only',
            )
        return Command(speed, twist.stamp_ns, True)
