"""CDR for the graph's 1 kHz topics, one message at a time: fixed-layout encoders, decoders.

rclpy converts a Python message to C and then to CDR on every publish, and back on every
take: 15-20 us a message here, against about 2 us for the bytes alone. The hot topics are
therefore published and taken raw. The stage's wrench, joint state and clock messages always
have the same strings (frame_id, the joint's name), so their bytes have a fixed layout: each
encoder builds them once from the layout table (``force_control.layouts``, which the
vectorised bag decoder reads too) and writes the stamp and values in place. The controller's
state has a fixed label too; its command (a Float64MultiArray whose label echoes a stamp) and
the decoders walk the layout per message. Little-endian is written, both byte orders are read.
No ROS imports: tests compare with rclpy's serializer and deserializer.
"""

from __future__ import annotations

import struct
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from force_control import layouts, protocol
from force_control.errors import ForceControlError

ENCAPSULATION = b'\x00\x01\x00\x00'  # CDR, little-endian
_BYTE_ORDERS = {b'\x00\x00': '>', b'\x00\x01': '<'}  # CDR big-endian, little-endian


class WireError(ForceControlError):
    """Bytes that are not the expected CDR message."""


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


def _along(axis: tuple[float, float, float], value: float) -> tuple[float, float, float]:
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

    def encode(self, stamp_ns: int, force_n: float) -> bytes:
        struct.pack_into('<iI', self._data, self._stamp, *divmod(stamp_ns, 1_000_000_000))
        struct.pack_into('<3d', self._data, self._force, *_along(self._axis, force_n))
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
        struct.pack_into('<iI', self._data, self._stamp, *divmod(stamp_ns, 1_000_000_000))
        struct.pack_into('<3d', self._data, self._linear, *_along(self._axis, speed_m_per_s))
        return bytes(self._data)


class JointStateEncoder:
    """sensor_msgs/JointState of one named joint: position, velocity, effort."""

    def __init__(self, joint_name: str) -> None:
        built = _Builder(layouts.JOINT_STATE, {'name': [joint_name], 'position': 1, 'velocity': 1, 'effort': 1})
        self._stamp = built.offsets['stamp_ns']
        self._values = [built.offsets[name] for name in ('position', 'velocity', 'effort')]
        self._data = built.data

    def encode(self, stamp_ns: int, position_m: float, velocity_m_per_s: float, effort_n: float) -> bytes:
        struct.pack_into('<iI', self._data, self._stamp, *divmod(stamp_ns, 1_000_000_000))
        for offset, value in zip(self._values, (position_m, velocity_m_per_s, effort_n), strict=True):
            struct.pack_into('<d', self._data, offset, value)
        return bytes(self._data)


class ClockEncoder:
    """rosgraph_msgs/Clock."""

    def __init__(self) -> None:
        built = _Builder(layouts.CLOCK, {})
        self._stamp = built.offsets['stamp_ns']
        self._data = built.data

    def encode(self, stamp_ns: int) -> bytes:
        struct.pack_into('<iI', self._data, self._stamp, *divmod(stamp_ns, 1_000_000_000))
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
        self._floats = built.offsets['t_s']  # the eight doubles are contiguous
        self._mode, self._flags, self._stop = (built.offsets[n] for n in ('mode', 'flags', 'stop'))
        self._columns = [protocol.STATE_FIELDS.index(n) for n in self._FLOATS]
        self._codes = [protocol.STATE_FIELDS.index(n) for n in ('mode', 'flags', 'stop')]
        self._data = built.data

    def encode(self, stamp_ns: int, row: Sequence[float]) -> bytes:
        """The message of one state ``row`` (protocol.STATE_FIELDS) for the sample stamped ``stamp_ns``."""
        struct.pack_into('<iI', self._data, self._stamp, *divmod(stamp_ns, 1_000_000_000))
        struct.pack_into('<8d', self._data, self._floats, *(row[i] for i in self._columns))
        mode, flags, stop = (int(row[i]) for i in self._codes)
        struct.pack_into('<B', self._data, self._mode, mode)
        struct.pack_into('<I', self._data, self._flags, flags)
        struct.pack_into('<B', self._data, self._stop, stop)
        return bytes(self._data)


def decode_controller_state(data: bytes) -> tuple[float, ...]:
    """A force_control_msgs/ControllerState as a row of protocol.STATE_FIELDS (stamp in s)."""
    f = read_message(layouts.CONTROLLER_STATE, data)
    f['stamp_s'] = f['stamp_ns'] / 1e9
    return tuple(float(f[name]) for name in protocol.STATE_FIELDS)


def encode_float64_array(label: str, values: Sequence[float]) -> bytes:
    """std_msgs/Float64MultiArray with one layout dimension ``label`` of len(values)."""
    return Float64ArrayEncoder(label, len(values)).encode(values)


class _Reader:
    """Reads a CDR message field by field; WireError on anything out of place."""

    def __init__(self, data: bytes, what: str) -> None:
        self.data = data
        self.what = what
        self.order = _BYTE_ORDERS.get(bytes(data[:2])) if len(data) >= 4 else None
        if self.order is None:
            self.fail('not XCDR1 CDR (encapsulation header other than 00 00 or 00 01)')
        self.pos = 4

    def fail(self, why: str) -> None:
        msg = f'malformed {self.what} ({len(self.data)} bytes): {why}'
        raise WireError(msg)

    def read(self, fmt: str, count: int = 1) -> tuple[int | float, ...]:
        size = struct.calcsize(fmt)
        self.pos += -(self.pos - 4) % size
        end = self.pos + size * count
        if end > len(self.data):
            self.fail(f'ends at byte {len(self.data)}, before byte {end}')
        values = struct.unpack_from(f'{self.order}{count}{fmt}', self.data, self.pos)
        self.pos = end
        return values

    def uint32(self) -> int:
        return int(self.read('I')[0])

    def string(self) -> str:
        length = self.uint32()
        end = self.pos + length
        if length == 0 or end > len(self.data) or self.data[end - 1] != 0:
            self.fail(f'a string of {length} bytes that does not fit or is not terminated')
        try:
            text = bytes(self.data[self.pos : end - 1]).decode()
        except UnicodeDecodeError:
            self.fail('a string that is not UTF-8')
        self.pos = end
        return text

    def stamp_ns(self) -> int:
        sec, nanosec = self.read('i'), self.read('I')
        if not 0 <= int(nanosec[0]) < 1_000_000_000:
            self.fail(f'nanosec {nanosec[0]} out of [0, 1e9)')
        return int(sec[0]) * 1_000_000_000 + int(nanosec[0])

    def count(self, per_item: int) -> int:
        """A sequence length, checked against the bytes left (``per_item`` bytes at least each)."""
        n = self.uint32()
        if n * per_item > len(self.data) - self.pos:
            self.fail(f'a sequence of {n} items in {len(self.data) - self.pos} bytes')
        return n


def read_message(type_name: str, data: bytes) -> dict[str, Any]:
    """Every field of a fixed-layout message (``force_control.layouts``), by name.

    Times come as integer ns, strings as str, sequences as tuples, dimensions as
    (label, size, stride) tuples. WireError if the bytes are not such a message.
    """
    reader = _Reader(data, type_name.rsplit('/', 1)[-1])
    fields: dict[str, Any] = {}
    for name, kind in layouts.LAYOUTS[type_name]:
        if kind == layouts.TIME:
            fields[name] = reader.stamp_ns()
        elif kind == layouts.STRING:
            fields[name] = reader.string()
        elif kind == layouts.STRINGS:
            fields[name] = tuple(reader.string() for _ in range(reader.count(5)))
        elif kind == layouts.FLOAT64:
            fields[name] = float(reader.read('d')[0])
        elif kind == layouts.FLOAT64S:
            count = reader.count(8)
            fields[name] = tuple(float(v) for v in reader.read('d', count)) if count else ()
        elif kind == layouts.UINT32:
            fields[name] = reader.uint32()
        elif kind == layouts.UINT8:
            fields[name] = int(reader.read('B')[0])
        elif kind == layouts.DIMS:
            dims = []
            for _ in range(reader.count(16)):  # a label (length + at least its NUL), size, stride
                label = reader.string()
                size, stride = reader.read('I', 2)
                dims.append((label, int(size), int(stride)))
            fields[name] = tuple(dims)
    return fields


@dataclass(frozen=True)
class Wrench:
    """geometry_msgs/WrenchStamped as the controller reads it."""

    stamp_ns: int
    frame_id: str
    force: tuple[float, float, float]
    torque: tuple[float, float, float]


def decode_wrench(data: bytes) -> Wrench:
    f = read_message(layouts.WRENCH_STAMPED, data)
    return Wrench(
        f['stamp_ns'],
        f['frame_id'],
        (f['force_x'], f['force_y'], f['force_z']),
        (f['torque_x'], f['torque_y'], f['torque_z']),
    )


@dataclass(frozen=True)
class Twist:
    """geometry_msgs/TwistStamped as the stage reads it."""

    stamp_ns: int
    frame_id: str
    linear: tuple[float, float, float]
    angular: tuple[float, float, float]


def decode_twist(data: bytes) -> Twist:
    f = read_message(layouts.TWIST_STAMPED, data)
    return Twist(
        f['stamp_ns'],
        f['frame_id'],
        (f['linear_x'], f['linear_y'], f['linear_z']),
        (f['angular_x'], f['angular_y'], f['angular_z']),
    )


@dataclass(frozen=True)
class JointStates:
    """sensor_msgs/JointState as the controller reads it: names and positions."""

    stamp_ns: int
    names: tuple[str, ...]
    positions: tuple[float, ...]


def decode_joint_states(data: bytes) -> JointStates:
    f = read_message(layouts.JOINT_STATE, data)
    return JointStates(f['stamp_ns'], f['name'], f['position'])


@dataclass(frozen=True)
class Float64Array:
    """std_msgs/Float64MultiArray: its dimensions' labels and its values."""

    labels: tuple[str, ...]
    values: tuple[float, ...]


def decode_float64_array(data: bytes) -> Float64Array:
    f = read_message(layouts.FLOAT64_MULTI_ARRAY, data)
    return Float64Array(tuple(label for label, _, _ in f['dims']), f['data'])
