"""CDR for the graph's 1 kHz topics, one message at a time: the fixed-layout encoders.

rclpy converts a Python message to C and then to CDR on every publish, and back on every
take: 15-20 us a message here, against about 2 us for the bytes alone. The hot topics are
therefore published and taken raw. The stage's wrench, joint state and clock messages always
have the same strings (frame_id, the joint's name), so their bytes have a fixed layout: each
encoder builds them once from the layout table (``force_control.layouts``, which the
vectorised bag decoder reads too) and writes the stamp and values in place. The controller's
state has a fixed label too; its command (a Float64MultiArray whose label echoes a stamp)
is laid out per message. Little-endian is written; force_control.ros.wire_read reads both byte
orders. No ROS imports: tests compare with rclpy's serializer and deserializer.
"""

from __future__ import annotations

import operator
import struct
from collections.abc import Iterable, Mapping, Sequence
from typing import Any

from force_control import layouts, protocol
from force_control.errors import ForceControlError

ENCAPSULATION = b'\x00\x01\x00\x00'  # CDR, little-endian


# Built once: a message's stamp packed without struct's format cache lookup.
_STAMP = struct.Struct('<iI')


class WireError(ForceControlError):
    """Bytes that are not the expected CDR message."""


def _span(data: bytes | bytearray, fields: Sequence[tuple[int, str]]) -> tuple[struct.Struct, tuple[bytes, ...]]:
    """One struct writing the fields (offset, struct format, in order) of a message's ``data`` in
    one pack from the first field's offset, and the bytes between each field and the next (a
    string's, a count's, padding; none if they touch) as ``data`` has them: an encoder passes
    each before the field it precedes. A message one pack_into a sample, not one per field."""
    formats, gaps = ['<', fields[0][1]], []
    end = fields[0][0] + struct.calcsize(f'<{fields[0][1]}')
    for offset, fmt in fields[1:]:
        formats.append(f'{offset - end}s{fmt}')
        gaps.append(bytes(data[end:offset]))
        end = offset + struct.calcsize(f'<{fmt}')
    return struct.Struct(''.join(formats)), tuple(gaps)


class _Builder:
    """Builds a message's bytes from its layout, remembering where each number goes."""

    def __init__(self, type_name: str, constants: Mapping[str, Any]) -> None:
        self.data = bytearray(ENCAPSULATION)
        self.offsets: dict[str, int] = {}
        for name, kind in layouts.LAYOUTS[type_name]:
            value = constants.get(name)
            if kind == layouts.TIME:
                self.offsets[name] = self._field(4, 8)
            elif kind == layouts.STRING:
                self._string(value or '')
            elif kind == layouts.STRINGS:
                self._uint32(len(value or ()))
                for text in value or ():
                    self._string(text)
            elif kind == layouts.FLOAT64:
                self.offsets[name] = self._field(8, 8)
            elif kind == layouts.FLOAT64S:
                count = int(value or 0)  # the sequence's fixed length
                self._uint32(count)
                if count:
                    self.offsets[name] = self._field(8, 8 * count)
            elif kind == layouts.UINT32:
                self.offsets[name] = self._field(4, 4)
                struct.pack_into('<I', self.data, self.offsets[name], int(value or 0))
            elif kind == layouts.UINT8:
                self.offsets[name] = self._field(1, 1)
            elif kind == layouts.DIMS:
                self._uint32(len(value or ()))
                for label, size, stride in value or ():
                    self._string(label)
                    self._uint32(size)
                    self._uint32(stride)
        # Fast DDS pads a payload to a multiple of 4 bytes on some transports and not on others:
        # pad it here, so that every reader (and a bag) gets the same bytes whichever way it came.
        self.data += b'\x00' * (-len(self.data) % 4)

    def _field(self, align: int, size: int) -> int:
        self.data += b'\x00' * (-(len(self.data) - len(ENCAPSULATION)) % align)
        offset = len(self.data)
        self.data += b'\x00' * size
        return offset

    def _uint32(self, value: int) -> None:
        struct.pack_into('<I', self.data, self._field(4, 4), value)

    def _string(self, text: str) -> None:
        encoded = text.encode() + b'\x00'
        self._uint32(len(encoded))
        self.data += encoded


def along(axis: tuple[float, float, float], value: float) -> tuple[float, float, float]:
    """``value`` times the unit ``axis``; exactly 0.0 where the axis has no component (not -0.0,
    nor NaN for an infinite value)."""
    x, y, z = axis
    return (x * value if x else 0.0, y * value if y else 0.0, z * value if z else 0.0)


class WrenchEncoder:
    """geometry_msgs/WrenchStamped with a fixed frame_id whose force lies along a fixed unit axis
    of that frame (default +z); the torque is zero."""

    def __init__(self, frame_id: str, axis: tuple[float, float, float] = (0.0, 0.0, 1.0)) -> None:
        built = _Builder(layouts.WRENCH_STAMPED, {'frame_id': frame_id})
        self._stamp, self._force = built.offsets['stamp_ns'], built.offsets['force_x']
        self._axis = axis
        self._data = built.data
        self._sample, (self._frame,) = _span(built.data, ((self._stamp, 'iI'), (self._force, '3d')))

    def encode(self, stamp_ns: int, force_n: float) -> bytes:
        sec, nanosec = divmod(stamp_ns, 1_000_000_000)
        self._sample.pack_into(self._data, self._stamp, sec, nanosec, self._frame, *along(self._axis, force_n))
        return bytes(self._data)

    def encode_wrench(self, stamp_ns: int, force_n: Iterable[float], torque_n_m: Iterable[float]) -> bytes:
        """A whole wrench (a flange sensor's): force then torque, each three components of the frame."""
        _STAMP.pack_into(self._data, self._stamp, *divmod(stamp_ns, 1_000_000_000))
        struct.pack_into('<6d', self._data, self._force, *force_n, *torque_n_m)  # torque follows force
        return bytes(self._data)


class Vector3Encoder:
    """geometry_msgs/Vector3Stamped with a fixed frame_id (the controller's surface normal)."""

    def __init__(self, frame_id: str) -> None:
        built = _Builder(layouts.VECTOR3_STAMPED, {'frame_id': frame_id})
        self._stamp, self._vector = built.offsets['stamp_ns'], built.offsets['x']
        self._data = built.data

    def encode(self, stamp_ns: int, vector: Iterable[float]) -> bytes:
        _STAMP.pack_into(self._data, self._stamp, *divmod(stamp_ns, 1_000_000_000))
        struct.pack_into('<3d', self._data, self._vector, *vector)
        return bytes(self._data)


class TwistEncoder:
    """geometry_msgs/TwistStamped with a fixed frame_id: a linear velocity along a fixed unit axis."""

    def __init__(self, frame_id: str, axis: tuple[float, float, float]) -> None:
        built = _Builder(layouts.TWIST_STAMPED, {'frame_id': frame_id})
        self._stamp, self._linear = built.offsets['stamp_ns'], built.offsets['linear_x']
        self._axis = axis
        self._data = built.data

    def encode(self, stamp_ns: int, speed_m_per_s: float) -> bytes:
        """The twist stamped ``stamp_ns`` (the sample it answers) of ``speed_m_per_s`` along the axis."""
        _STAMP.pack_into(self._data, self._stamp, *divmod(stamp_ns, 1_000_000_000))
        struct.pack_into('<3d', self._data, self._linear, *along(self._axis, speed_m_per_s))
        return bytes(self._data)

    def encode_twist(self, stamp_ns: int, twist: Iterable[float]) -> bytes:
        """The whole twist stamped ``stamp_ns``: linear (m/s) then angular (rad/s), in the frame
        (the six are adjacent in TwistStamped)."""
        _STAMP.pack_into(self._data, self._stamp, *divmod(stamp_ns, 1_000_000_000))
        struct.pack_into('<6d', self._data, self._linear, *twist)
        return bytes(self._data)


class JointStateEncoder:
    """sensor_msgs/JointState of named joints (one, or an arm's in its URDF's order): position,
    velocity, effort of each."""

    def __init__(self, joint_names: str | Sequence[str]) -> None:
        names = [joint_names] if isinstance(joint_names, str) else list(joint_names)
        count = len(names)
        built = _Builder(layouts.JOINT_STATE, {'name': names, 'position': count, 'velocity': count, 'effort': count})
        self._stamp = built.offsets['stamp_ns']
        self._values = [built.offsets[name] for name in ('position', 'velocity', 'effort')]
        self._format = f'<{count}d'
        self._data = built.data
        # One joint's state: the stamp, the names and each value's count between its values.
        self._one, self._gaps = _span(built.data, [(self._stamp, 'iI')] + [(offset, 'd') for offset in self._values])

    def encode(self, stamp_ns: int, position_m: float, velocity_m_per_s: float, effort_n: float) -> bytes:
        """One joint's state."""
        sec, nanosec = divmod(stamp_ns, 1_000_000_000)
        names, before_velocity, before_effort = self._gaps
        self._one.pack_into(
            self._data, self._stamp, sec, nanosec, names, position_m, before_velocity, velocity_m_per_s,
            before_effort, effort_n,
        )  # fmt: skip
        return bytes(self._data)

    def encode_joints(
        self, stamp_ns: int, positions: Iterable[float], velocities: Iterable[float], efforts: Iterable[float]
    ) -> bytes:
        """Every joint's state, in the names' order."""
        _STAMP.pack_into(self._data, self._stamp, *divmod(stamp_ns, 1_000_000_000))
        for offset, values in zip(self._values, (positions, velocities, efforts), strict=True):
            struct.pack_into(self._format, self._data, offset, *values)
        return bytes(self._data)


class ClockEncoder:
    """rosgraph_msgs/Clock."""

    def __init__(self) -> None:
        built = _Builder(layouts.CLOCK, {})
        self._stamp = built.offsets['stamp_ns']
        self._data = built.data

    def encode(self, stamp_ns: int) -> bytes:
        _STAMP.pack_into(self._data, self._stamp, *divmod(stamp_ns, 1_000_000_000))
        return bytes(self._data)


class Float64ArrayEncoder:
    """std_msgs/Float64MultiArray with one fixed layout dimension and ``size`` values."""

    def __init__(self, label: str, size: int) -> None:
        built = _Builder(layouts.FLOAT64_MULTI_ARRAY, {'dims': [(label, size, size)], 'data': size})
        self._values = built.offsets.get('data', 0)
        self._format = f'<{size}d'
        self._data = built.data

    def encode(self, values: Sequence[float]) -> bytes:
        struct.pack_into(self._format, self._data, self._values, *values)
        return bytes(self._data)


class ControllerStateEncoder:
    """force_control_msgs/ControllerState with a fixed frame_id, from a row of STATE_FIELDS."""

    _FLOATS = ('t_s', 'f_d_n', 'fd_dot_n_per_s', 'f_n', 'df_n', 'xd_dot_m_per_s', 'command', 'gamma_hat_m_per_n')

    def __init__(self, frame_id: str) -> None:
        built = _Builder(layouts.CONTROLLER_STATE, {'frame_id': frame_id})
        self._stamp = built.offsets['stamp_ns']
        floats = built.offsets['t_s']  # the eight doubles are contiguous
        mode, flags, stop = (built.offsets[n] for n in ('mode', 'flags', 'stop'))
        # One state a sample: the columns picked and the fields packed by objects built once.
        self._pick_floats = operator.itemgetter(*(protocol.STATE_FIELDS.index(n) for n in self._FLOATS))
        self._pick_codes = operator.itemgetter(*(protocol.STATE_FIELDS.index(n) for n in ('mode', 'flags', 'stop')))
        self._data = built.data
        self._state, self._gaps = _span(
            built.data,
            ((self._stamp, 'iI'), (floats, '8d'), (mode, 'B'), (flags, 'I'), (stop, 'B')),
        )

    def encode(self, stamp_ns: int, row: Sequence[float]) -> bytes:
        """The message of one state ``row`` (protocol.STATE_FIELDS) for the sample stamped ``stamp_ns``."""
        sec, nanosec = divmod(stamp_ns, 1_000_000_000)
        mode, flags, stop = self._pick_codes(row)
        frame, before_mode, before_flags, before_stop = self._gaps
        self._state.pack_into(
            self._data, self._stamp, sec, nanosec, frame, *self._pick_floats(row), before_mode, int(mode),
            before_flags, int(flags), before_stop, int(stop),
        )  # fmt: skip
        return bytes(self._data)


class StageTruthEncoder:
    """force_control_msgs/StageTruth with a fixed frame_id: a sample's five true values."""

    def __init__(self, frame_id: str) -> None:
        built = _Builder(layouts.STAGE_TRUTH, {'frame_id': frame_id})
        self._stamp = built.offsets['stamp_ns']
        self._data = built.data
        # The stamp, the frame, then five contiguous doubles.
        self._sample, (self._frame,) = _span(
            built.data, ((self._stamp, 'iI'), (built.offsets['contact_force_n'], '5d'))
        )

    def encode(
        self, stamp_ns: int, force_n: float, position_m: float, velocity: float, reference: float, stiffness: float
    ) -> bytes:
        sec, nanosec = divmod(stamp_ns, 1_000_000_000)
        self._sample.pack_into(
            self._data, self._stamp, sec, nanosec, self._frame, force_n, position_m, velocity, reference, stiffness
        )
        return bytes(self._data)


class ArmTruthEncoder:
    """force_control_msgs/ArmTruth with a fixed frame_id, joint count and plate stiffness: a
    simulated arm's sample of true values (rclpy's conversion of it cost a tick's tenth)."""

    def __init__(self, frame_id: str, joints: int, plate_stiffness_n_per_m: float) -> None:
        built = _Builder(layouts.ARM_TRUTH, {'frame_id': frame_id, 'joint_setpoints_rad': joints})
        offsets = built.offsets
        self._stamp, self._wrench, self._spring = (
            offsets['stamp_ns'],
            offsets['contact_force_x'],
            offsets['spring_force_n'],
        )
        self._tip, self._limited = offsets['tip_x'], offsets['limited_commands']
        self._contact = offsets['surface_normal_x']
        self._setpoints = offsets.get('joint_setpoints_rad', 0)
        self._format = f'<{joints}d'
        self._data = built.data
        struct.pack_into('<d', self._data, offsets['plate_stiffness_n_per_m'], plate_stiffness_n_per_m)

    def encode(
        self,
        stamp_ns: int,
        wrench: Iterable[float],
        spring_force_n: float,
        tip_m: Iterable[float],
        setpoints_rad: Iterable[float],
        limited_commands: int,
        contact: Iterable[float],
    ) -> bytes:
        """``wrench``: the contact force then torque (six), ``tip_m`` three, ``setpoints_rad`` one
        per joint, ``contact`` ten (sim_stage.arm.model.surface_contact: the surface's normal, the
        normal force, the friction force, the point on the surface)."""
        data = self._data
        _STAMP.pack_into(data, self._stamp, *divmod(stamp_ns, 1_000_000_000))
        struct.pack_into('<6d', data, self._wrench, *wrench)
        struct.pack_into('<d', data, self._spring, spring_force_n)
        struct.pack_into('<3d', data, self._tip, *tip_m)
        struct.pack_into(self._format, data, self._setpoints, *setpoints_rad)
        struct.pack_into('<I', data, self._limited, limited_commands)
        struct.pack_into('<10d', data, self._contact, *contact)
        return bytes(data)


def encode_float64_array(label: str, values: Sequence[float]) -> bytes:
    """std_msgs/Float64MultiArray with one layout dimension ``label`` of len(values)."""
    return Float64ArrayEncoder(label, len(values)).encode(values)


class LabelledArrayEncoder:
    """std_msgs/Float64MultiArray of ``size`` values whose one dimension's label changes from
    message to message (a command's sample echo): one layout per label length, built once, the
    label and the values written in place."""

    _LABEL_AT = 12  # after the encapsulation, the dimension count and the label's length

    def __init__(self, size: int) -> None:
        self._size = size
        self._format = f'<{size}d'
        self._layouts: dict[int, tuple[bytearray, int]] = {}  # label length: (bytes, values' offset)

    def encode(self, label: str, values: Iterable[float]) -> bytes:
        text = label.encode()
        layout = self._layouts.get(len(text))
        if layout is None:
            built = _Builder(
                layouts.FLOAT64_MULTI_ARRAY, {'dims': [(label, self._size, self._size)], 'data': self._size}
            )
            layout = self._layouts[len(text)] = (built.data, built.offsets.get('data', 0))
        data, offset = layout
        data[self._LABEL_AT : self._LABEL_AT + len(text)] = text
        struct.pack_into(self._format, data, offset, *values)
        return bytes(data)
