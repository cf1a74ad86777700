"""Fixed-layout CDR encoders for the stage's 1 kHz topics: serialize once, patch numbers.

rclpy's publish converts a Python message to C and then to CDR on every call, which is most
of the stage's time per tick. The stage's wrench, joint state and clock messages always
have the same strings (frame_id, the joint's name), so their CDR bytes have a fixed layout:
each encoder builds the bytes once and writes the stamp and values into them in place; the
stage publishes the bytes raw. Layouts follow XCDR1 little-endian (the ROS 2 default):
a 4-byte encapsulation header, then each primitive aligned to its size from the end of it.
No ROS imports: tests compare the bytes with rclpy's serializer.
"""

from __future__ import annotations

import struct

ENCAPSULATION = b'\x00\x01\x00\x00'  # CDR, little-endian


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
