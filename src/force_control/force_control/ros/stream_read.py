"""The loop's per-sample streams read at one struct unpack a message: commands and wrenches.

Two streams are read at the loop's rate by the nodes' Python: the commands (std_msgs/
Float64MultiArray whose one dimension's label echoes the sample they answer, as
force_control.ros.wire.LabelledArrayEncoder writes them) and the stamped six-vectors
(geometry_msgs/WrenchStamped from the sensor, TwistStamped to a Cartesian servo). A
``MessageReader`` (force_control.ros.wire_read) reads them field by field from the values it
unpacks; these readers know the two layouts exactly, so a message of one of them is one unpack
and a few comparisons (a command in a quarter of the reader's time). Any other message - the
other byte order, another label, frame or count, bytes that are not the message - goes to the
stream's ``MessageReader``, with its fields and its errors (WireError): what a reader returns
is what wire_read's decoders return for the same bytes, which the tests check on both paths.
No ROS imports.
"""

from __future__ import annotations

import struct

from force_control import layouts, protocol
from force_control.ros.wire_read import MessageReader, StampedVectors, decode_float64_array, decode_stamped_vectors

_LITTLE = b'\x00\x01'  # the XCDR1 encapsulation of little-endian CDR
_ECHO = protocol.SAMPLE_ECHO_PREFIX.encode()


def _pad(position: int, alignment: int) -> int:
    """Bytes from ``position`` (of the message, after its 4-byte encapsulation) to ``alignment``."""
    return -(position - 4) % alignment


class CommandReader:
    """Commands on a Float64MultiArray stream: ``read(data)`` gives (values, the sample echoed
    (stamp, ns; None: none), whether the message carried a label to say so) or WireError."""

    def __init__(self) -> None:
        self._reader = MessageReader(layouts.FLOAT64_MULTI_ARRAY)
        # By message length: the struct of a one-dimension array with that label length.
        self._layouts: dict[int, tuple[struct.Struct, int, int]] = {}

    def read(self, data: bytes) -> tuple[tuple[float, ...], int | None, bool]:
        layout = self._layouts.get(len(data)) or self._learn(data)
        if layout is not None and data[:2] == _LITTLE:
            unpacked, label_length, count = layout
            values = unpacked.unpack_from(data)
            label = values[2]
            # One dimension, its label of the learned length and a sample's echo, every value there.
            if values[0] == 1 and values[1] == label_length and values[6] == count and label.startswith(_ECHO):
                digits = label[len(_ECHO) : -1]
                if label[-1] == 0 and digits.isdigit():  # bytes: ASCII digits only, as the echo writes them
                    return values[7:], int(digits), True
        msg = decode_float64_array(data, self._reader)
        label_text = msg.labels[0] if msg.labels else ''
        return msg.values, protocol.parse_sample_echo(label_text), bool(label_text)

    def _learn(self, data: bytes) -> tuple[struct.Struct, int, int] | None:
        """The layout of a one-dimension labelled array as long as ``data``, from its label's length."""
        if len(data) < 12 or data[:2] != _LITTLE:
            return None
        (label_length,) = struct.unpack_from('<I', data, 8)
        after_label = 12 + label_length
        after_counts = after_label + _pad(after_label, 4) + 16  # size, stride, data_offset, count
        first_value = after_counts + _pad(after_counts, 8)
        count, spare = divmod(len(data) - first_value, 8)
        if count < 0 or spare:
            return None
        fmt = f'<4xII{label_length}s{_pad(after_label, 4)}xIIII{_pad(after_counts, 8)}x{count}d'
        layout = (struct.Struct(fmt), label_length, count)
        if len(self._layouts) < 16:  # a stream keeps one or two lengths; bytes that are not one, not kept
            self._layouts[len(data)] = layout
        return layout


class StampedVectorsReader:
    """A stamped six-vector stream (``type_name``: WrenchStamped or TwistStamped): ``read(data)``
    gives its StampedVectors, or WireError."""

    def __init__(self, type_name: str) -> None:
        self.type_name = type_name
        self._reader = MessageReader(type_name)
        self._layouts: dict[int, struct.Struct] = {}  # by message length: the frame_id's length says
        self._frames: dict[bytes, str] = {}  # a stream repeats its frame: each decoded once

    def read(self, data: bytes) -> StampedVectors:
        unpacked = self._layouts.get(len(data)) or self._learn(data)
        if unpacked is not None and data[:2] == _LITTLE:
            sec, nanosec, frame_length, frame, x, y, z, a, b, c = unpacked.unpack_from(data)
            name = self._frames.get(frame)
            # A frame one byte shorter with a byte more padding is as long: its length says which.
            if name is not None and frame_length == len(frame) and nanosec < 1_000_000_000:
                return StampedVectors(sec * 1_000_000_000 + nanosec, name, (x, y, z), (a, b, c))
        vectors = decode_stamped_vectors(self.type_name, data, self._reader)
        if unpacked is not None and len(self._frames) < 16:  # the frame as the field-by-field read has it
            self._frames.setdefault(vectors.frame_id.encode() + b'\x00', vectors.frame_id)
        return vectors

    def _learn(self, data: bytes) -> struct.Struct | None:
        """The layout of a six-vector as long as ``data``, from its frame_id's length."""
        if len(data) < 16 or data[:2] != _LITTLE:
            return None
        (frame_length,) = struct.unpack_from('<I', data, 12)
        after_frame = 16 + frame_length
        unpacked = struct.Struct(f'<4xiII{frame_length}s{_pad(after_frame, 8)}x6d')  # sec is signed
        if unpacked.size != len(data):
            return None
        if len(self._layouts) < 16:
            self._layouts[len(data)] = unpacked
        return unpacked
