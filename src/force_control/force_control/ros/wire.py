"""CDR for the graph's 1 kHz topics, one message at a time: fixed-layout encoders, decoders.

rclpy converts a Python message to C and then to CDR on every publish, and back on every
take: 15-20 us a message here, against about 2 us for the bytes alone. The hot topics are
therefore published and taken raw. The stage's wrench, joint state and clock messages always
have the same strings (frame_id, the joint's name), so their bytes have a fixed layout: each
encoder builds them once and writes the stamp and values in place. The controller's state
has a fixed label too; its command (a Float64MultiArray whose label echoes a stamp) and the
decoders walk the layout per message. Layouts follow XCDR1 (the ROS 2 default): a 4-byte
encapsulation header, then each primitive aligned to its size from the end of it;
little-endian is written, both byte orders are read. (force_control.bags.decode decodes whole bags
at once with NumPy; this is the live, per-message side.)
No ROS imports: tests compare with rclpy's serializer and deserializer.
"""

from __future__ import annotations

import struct
from collections.abc import Sequence
from dataclasses import dataclass

from force_control.errors import ForceControlError

ENCAPSULATION = b'\x00\x01\x00\x00'  # CDR, little-endian
_BYTE_ORDERS = {b'\x00\x00': '>', b'\x00\x01': '<'}  # CDR big-endian, little-endian


class WireError(ForceControlError):
    """Bytes that are not the expected CDR message."""


class _Layout:
    """Builds a message's bytes field by field, remembering where each number goes."""

    def __init__(self) -> None:
        self.data = bytearray(ENCAPSULATION)

    def _align(self, size: int) -> None:
        self.data += b'\x00' * (-(len(self.data) - len(ENCAPSULATION)) % size)

    def field(self, fmt: str) -> int:
        size = struct.calcsize(fmt)
        self._align(size)
        offset = len(self.data)
        self.data += b'\x00' * size
        return offset

    def uint32(self, value: int) -> None:
        struct.pack_into('<I', self.data, self.field('<I'), value)

    def string(self, text: str) -> None:
        encoded = text.encode() + b'\x00'
        self.uint32(len(encoded))
        self.data += encoded


def _stamp(layout: _Layout) -> int:
    sec = layout.field('<i')
    layout.field('<I')  # nanosec follows sec at once (both 4 bytes)
    return sec


class WrenchEncoder:
    """geometry_msgs/WrenchStamped with a fixed frame_id; only force.z is non-zero."""

    def __init__(self, frame_id: str) -> None:
        layout = _Layout()
        self._stamp = _stamp(layout)
        layout.string(frame_id)
        self._force = layout.field('<d')  # force.x; y, z and the torque follow, 8-aligned
        for _ in range(5):
            layout.field('<d')
        self._data = layout.data

    def encode(self, stamp_ns: int, force_z_n: float) -> bytes:
        struct.pack_into('<iI', self._data, self._stamp, *divmod(stamp_ns, 1_000_000_000))
        struct.pack_into('<d', self._data, self._force + 16, force_z_n)
        return bytes(self._data)


class JointStateEncoder:
    """sensor_msgs/JointState of one named joint: position, velocity, effort."""

    def __init__(self, joint_name: str) -> None:
        layout = _Layout()
        self._stamp = _stamp(layout)
        layout.string('')  # frame_id
        layout.uint32(1)
        layout.string(joint_name)
        self._values = []
        for _ in range(3):  # position, velocity, effort: sequence<double> of length 1
            layout.uint32(1)
            self._values.append(layout.field('<d'))
        self._data = layout.data

    def encode(self, stamp_ns: int, position_m: float, velocity_m_per_s: float, effort_n: float) -> bytes:
        struct.pack_into('<iI', self._data, self._stamp, *divmod(stamp_ns, 1_000_000_000))
        for offset, value in zip(self._values, (position_m, velocity_m_per_s, effort_n), strict=True):
            struct.pack_into('<d', self._data, offset, value)
        return bytes(self._data)


class ClockEncoder:
    """rosgraph_msgs/Clock."""

    def __init__(self) -> None:
        layout = _Layout()
        self._stamp = _stamp(layout)
        self._data = layout.data

    def encode(self, stamp_ns: int) -> bytes:
        struct.pack_into('<iI', self._data, self._stamp, *divmod(stamp_ns, 1_000_000_000))
        return bytes(self._data)


class Float64ArrayEncoder:
    """std_msgs/Float64MultiArray with one fixed layout dimension and ``size`` values."""

    def __init__(self, label: str, size: int) -> None:
        layout = _Layout()
        layout.uint32(1)  # layout.dim: one dimension
        layout.string(label)
        layout.uint32(size)  # size
        layout.uint32(size)  # stride
        layout.uint32(0)  # data_offset
        layout.uint32(size)
        self._values = layout.field('<d')
        self._format = f'<{size}d'
        layout.data += b'\x00' * (8 * (size - 1))
        self._data = layout.data

    def encode(self, values: Sequence[float]) -> bytes:
        struct.pack_into(self._format, self._data, self._values, *values)
        return bytes(self._data)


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


@dataclass(frozen=True)
class Wrench:
    """geometry_msgs/WrenchStamped as the controller reads it."""

    stamp_ns: int
    frame_id: str
    force: tuple[float, float, float]
    torque: tuple[float, float, float]


def decode_wrench(data: bytes) -> Wrench:
    reader = _Reader(data, 'WrenchStamped')
    stamp = reader.stamp_ns()
    frame = reader.string()
    values = tuple(float(v) for v in reader.read('d', 6))
    return Wrench(stamp, frame, (values[0], values[1], values[2]), (values[3], values[4], values[5]))


@dataclass(frozen=True)
class Float64Array:
    """std_msgs/Float64MultiArray: its dimensions' labels and its values."""

    labels: tuple[str, ...]
    values: tuple[float, ...]


def decode_float64_array(data: bytes) -> Float64Array:
    reader = _Reader(data, 'Float64MultiArray')
    labels = []
    for _ in range(reader.count(16)):  # a label (length + at least its NUL), size, stride
        labels.append(reader.string())
        reader.read('I', 2)
    reader.uint32()  # data_offset
    count = reader.count(8)
    values = reader.read('d', count) if count else ()  # no alignment before an empty sequence
    return Float64Array(tuple(labels), tuple(float(v) for v in values))
