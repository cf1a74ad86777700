"""Reading the graph's 1 kHz topics from their CDR, one message at a time.

``read_message`` walks a fixed-layout message (``force_control.layouts``) field by field and
checks each: bytes that are not the message are a WireError naming what is out of place. A
``MessageReader`` reads a stream of one type the same way but faster: a stream usually keeps
one layout (the same frame_id, the same joint names, a label of the same length), so it learns
where each number, length and string of a message lies, as one struct, and unpacks a next
message of that layout at once - 2 to 4 times less Python than the walk. Both byte orders are
read. No ROS imports: tests compare with rclpy's deserializer.
"""

from __future__ import annotations

import operator
import struct
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any, NamedTuple, NoReturn

from force_control import layouts, protocol
from force_control.ros.wire import WireError

_BYTE_ORDERS = {b'\x00\x00': '>', b'\x00\x01': '<'}  # CDR big-endian, little-endian

# A read of a message: (offset, struct format, role). Role 'value' is a number of the message,
# 'length' a string's length or a sequence's count, 'text' a string's bytes (its NUL included).
Read = tuple[int, str, str]


class _Reader:
    """Reads a CDR message field by field; WireError on anything out of place. ``reads``, when
    a list, gets every read in order: the layout a ``MessageReader`` learns."""

    def __init__(self, data: bytes, what: str, reads: list[Read] | None = None) -> None:
        self.data = data
        self.what = what
        self.reads = reads
        self.order = _BYTE_ORDERS.get(bytes(data[:2])) if len(data) >= 4 else None
        if self.order is None:
            self.fail('not XCDR1 CDR (encapsulation header other than 00 00 or 00 01)')
        self.pos = 4

    def fail(self, why: str) -> NoReturn:
        _fail(self.what, self.data, why)

    def read(self, fmt: str, count: int = 1, role: str = 'value') -> tuple[Any, ...]:
        size = struct.calcsize(fmt)
        self.pos += -(self.pos - 4) % size
        end = self.pos + size * count
        if end > len(self.data):
            self.fail(f'ends at byte {len(self.data)}, before byte {end}')
        values = struct.unpack_from(f'{self.order}{count}{fmt}', self.data, self.pos)
        if self.reads is not None and count:
            self.reads.append((self.pos, f'{count}{fmt}', role))
        self.pos = end
        return values

    def uint32(self, role: str = 'value') -> int:
        return int(self.read('I', role=role)[0])

    def string(self) -> str:
        length = self.uint32('length')
        end = self.pos + length
        if length == 0 or end > len(self.data) or self.data[end - 1] != 0:
            self.fail(f'a string of {length} bytes that does not fit or is not terminated')
        if self.reads is not None:
            self.reads.append((self.pos, f'{length}s', 'text'))
        text = _text(self, bytes(self.data[self.pos : end - 1]))
        self.pos = end
        return text

    def stamp_ns(self) -> int:
        sec, nanosec = self.read('i')[0], self.read('I')[0]
        return _stamp_ns(self, int(sec), int(nanosec))

    def count(self, per_item: int) -> int:
        """A sequence length, checked against the bytes left (``per_item`` bytes at least each)."""
        n = self.uint32('length')
        if n * per_item > len(self.data) - self.pos:
            self.fail(f'a sequence of {n} items in {len(self.data) - self.pos} bytes')
        return n


class _Replay:
    """``_Reader``'s reads of one message, replayed from the values a learned layout unpacked at
    once (its lengths and counts checked equal to the learned ones by the caller)."""

    def __init__(self, values: tuple[Any, ...], data: bytes, what: str) -> None:
        self.values = values
        self.data = data
        self.what = what
        self.next = 0

    def fail(self, why: str) -> NoReturn:
        _fail(self.what, self.data, why)

    def read(self, fmt: str, count: int = 1, role: str = 'value') -> tuple[Any, ...]:
        self.next += count
        return self.values[self.next - count : self.next]

    def uint32(self, role: str = 'value') -> int:
        self.next += 1
        return int(self.values[self.next - 1])

    def string(self) -> str:
        self.next += 2  # its length (the learned one), then its bytes
        raw = self.values[self.next - 1]
        if raw[-1] != 0:
            self.fail(f'a string of {len(raw)} bytes that does not fit or is not terminated')
        return _text(self, raw[:-1])

    def stamp_ns(self) -> int:
        self.next += 2
        return _stamp_ns(self, int(self.values[self.next - 2]), int(self.values[self.next - 1]))

    def count(self, per_item: int) -> int:
        return self.uint32()


def _fail(what: str, data: bytes, why: str) -> NoReturn:
    msg = f'malformed {what} ({len(data)} bytes): {why}'
    raise WireError(msg)


def _stamp_ns(reader: _Reader | _Replay, sec: int, nanosec: int) -> int:
    if not 0 <= nanosec < 1_000_000_000:
        reader.fail(f'nanosec {nanosec} out of [0, 1e9)')
    return sec * 1_000_000_000 + nanosec


def _text(reader: _Reader | _Replay, raw: bytes) -> str:
    try:
        return raw.decode()
    except UnicodeDecodeError:
        reader.fail('a string that is not UTF-8')


def read_message(type_name: str, data: bytes) -> dict[str, Any]:
    """Every field of a fixed-layout message (``force_control.layouts``), by name.

    Times come as integer ns, strings as str, sequences as tuples, dimensions as
    (label, size, stride) tuples. WireError if the bytes are not such a message.
    """
    return _walk(type_name, _Reader(data, type_name.rsplit('/', 1)[-1]))


def _walk(type_name: str, reader: _Reader | _Replay) -> dict[str, Any]:
    """The fields of ``type_name``'s layout, read one after the other from ``reader``."""
    return {name: _read_field(kind, reader) for name, kind in layouts.LAYOUTS[type_name]}


def _read_field(kind: str, reader: _Reader | _Replay) -> Any:
    """One field of layout kind ``kind``, read next from ``reader``."""
    if kind == layouts.TIME:
        return reader.stamp_ns()
    if kind == layouts.STRING:
        return reader.string()
    if kind == layouts.STRINGS:
        return tuple(reader.string() for _ in range(reader.count(5)))
    if kind == layouts.FLOAT64:
        return float(reader.read('d')[0])
    if kind == layouts.FLOAT64S:
        count = reader.count(8)
        return tuple(float(v) for v in reader.read('d', count)) if count else ()
    if kind == layouts.UINT32:
        return reader.uint32()
    if kind == layouts.UINT8:
        return int(reader.read('B')[0])
    if kind == layouts.DIMS:
        dims = []
        for _ in range(reader.count(16)):  # a label (length + at least its NUL), size, stride
            label = reader.string()
            size, stride = reader.read('I', 2)
            dims.append((label, int(size), int(stride)))
        return tuple(dims)
    msg = f'unknown layout kind {kind!r}'
    raise ValueError(msg)


# How a learned layout gets one field from the unpacked values (and the message, for errors).
Getter = Callable[[tuple[Any, ...], bytes], Any]


def _getter(kind: str, start: int, stop: int, what: str) -> Getter:
    """The field of kind ``kind`` that lies in the unpacked values [start, stop) of a learned
    layout, checked as ``_read_field`` checks it; the common kinds without a reader object."""
    if kind == layouts.FLOAT64S:
        return lambda values, data: tuple(values[start + 1 : stop])  # unpacked as floats already
    if kind == layouts.TIME:

        def stamp(values: tuple[Any, ...], data: bytes) -> int:
            sec, nanosec = values[start], values[start + 1]
            if not 0 <= nanosec < 1_000_000_000:
                _fail(what, data, f'nanosec {nanosec} out of [0, 1e9)')
            return int(sec) * 1_000_000_000 + int(nanosec)

        return stamp
    if kind == layouts.STRING:
        known: dict[bytes, str] = {}  # a stream repeats its strings: decode each once

        def string(values: tuple[Any, ...], data: bytes) -> str:
            raw = values[start + 1]
            text = known.get(raw)
            if text is None:
                replay = _Replay(values, data, what)
                replay.next = start
                text = replay.string()
                if len(known) < 16:
                    known[raw] = text
            return text

        return string
    if kind == layouts.DIMS:

        def dims(values: tuple[Any, ...], data: bytes) -> tuple[tuple[str, int, int], ...]:
            out = []
            at = start + 1  # after the count: each dimension's label (length, bytes), size, stride
            for _ in range(values[start]):
                raw = values[at + 1]
                if raw[-1] != 0:
                    _fail(what, data, f'a string of {len(raw)} bytes that does not fit or is not terminated')
                try:
                    label = raw[:-1].decode()
                except UnicodeDecodeError:
                    _fail(what, data, 'a string that is not UTF-8')
                out.append((label, int(values[at + 2]), int(values[at + 3])))
                at += 4
            return tuple(out)

        return dims

    def replayed(values: tuple[Any, ...], data: bytes) -> Any:
        replay = _Replay(values, data, what)
        replay.next = start
        return _read_field(kind, replay)

    return replayed


class MessageReader:
    """``read_message`` for a stream of one type, fast while the messages keep one layout.

    The first message is read field by field, and its layout learned. A next one of the same
    length and encapsulation is unpacked at once by the learned struct; if its lengths and
    counts are the learned ones it has that layout, and is read from the unpacked values (its
    strings' terminators and text checked as field by field). Any other message is read field
    by field, and its layout learned instead. The fields and errors are read_message's.
    """

    def __init__(self, type_name: str) -> None:
        self.type_name = type_name
        self._what = type_name.rsplit('/', 1)[-1]
        self._size = -1  # the learned layout's message length (-1: none learned)
        self._header = b''
        self._struct = struct.Struct('')
        self._lengths: Callable[[tuple[Any, ...]], tuple[int, ...]] = lambda values: ()  # its lengths and counts
        self._learned: tuple[int, ...] = ()  # ... and what they are
        # Each field from the unpacked values: the numbers as they are, by one itemgetter; the
        # rest (stamps, strings, sequences) by a getter each.
        self._numbers: tuple[str, ...] = ()
        self._pick_numbers: Callable[[tuple[Any, ...]], tuple[Any, ...]] = lambda values: ()
        self._plan: list[tuple[str, Getter]] = []

    def read(self, data: bytes) -> dict[str, Any]:
        if len(data) == self._size and data[:4] == self._header:
            values = self._struct.unpack_from(data)
            if self._lengths(values) == self._learned:
                fields = dict(zip(self._numbers, self._pick_numbers(values)))  # noqa: B905 - one length, by construction
                for name, get in self._plan:
                    fields[name] = get(values, data)
                return fields
        reads: list[Read] = []
        reader = _Reader(data, self._what, reads)
        fields = _walk(self.type_name, reader)
        self._learn(data, reader.order or '<', reads)
        return fields

    def _learn(self, data: bytes, order: str, reads: list[Read]) -> None:
        formats, pos, index = [order, '4x'], 4, 0  # after the encapsulation header
        lengths = []
        for offset, code, role in reads:
            if offset > pos:
                formats.append(f'{offset - pos}x')
            formats.append(code)
            if role == 'length':
                lengths.append(index)
            index += 1 if code.endswith('s') else int(code[:-1])
            pos = offset + struct.calcsize(code)
        self._struct = struct.Struct(''.join(formats))
        values = self._struct.unpack_from(data)
        self._lengths = _picker(lengths)  # the lengths and counts out of the unpacked values
        self._learned = self._lengths(values)
        self._header, self._size = bytes(data[:4]), len(data)
        # Where each field lies in the unpacked values: the walk over them says.
        replay = _Replay(values, data, self._what)
        numbers: list[tuple[str, int]] = []
        self._plan = []
        for name, kind in layouts.LAYOUTS[self.type_name]:
            start = replay.next
            _read_field(kind, replay)
            if kind in _NUMBERS:  # unpacked as the field's own float or int already
                numbers.append((name, start))
            else:
                self._plan.append((name, _getter(kind, start, replay.next, self._what)))
        self._numbers = tuple(name for name, _ in numbers)
        self._pick_numbers = _picker([start for _, start in numbers])


# The kinds a learned layout reads as they were unpacked (struct's 'd' gives floats, 'I' and 'B' ints).
_NUMBERS = (layouts.FLOAT64, layouts.UINT32, layouts.UINT8)


def _picker(indices: Sequence[int]) -> Callable[[tuple[Any, ...]], tuple[Any, ...]]:
    """The values at ``indices`` of a tuple, as a tuple: one C call (an itemgetter) per message."""
    if len(indices) > 1:
        return operator.itemgetter(*indices)
    if indices:
        index = indices[0]
        return lambda values: (values[index],)
    return lambda values: ()


def decode_controller_state(data: bytes) -> tuple[float, ...]:
    """A force_control_msgs/ControllerState as a row of protocol.STATE_FIELDS (stamp in s)."""
    f = read_message(layouts.CONTROLLER_STATE, data)
    f['stamp_s'] = f['stamp_ns'] / 1e9
    return tuple(float(f[name]) for name in protocol.STATE_FIELDS)


class StampedVectors(NamedTuple):  # one per sample: a tuple, not a frozen dataclass
    """A stamped six-vector: geometry_msgs/WrenchStamped (``linear`` the force, ``angular`` the
    torque) or TwistStamped (the linear and the angular velocity), as the nodes read them."""

    stamp_ns: int
    frame_id: str
    linear: tuple[float, float, float]
    angular: tuple[float, float, float]


# Each stamped six-vector type's two vector fields, linear part first (force_control.layouts).
SIX_VECTOR_FIELDS = {layouts.WRENCH_STAMPED: ('force', 'torque'), layouts.TWIST_STAMPED: ('linear', 'angular')}
# ... and the getters of their x, y and z fields (each sample's, so built once here).
_SIX_VECTOR_PICKS = {
    type_name: tuple(operator.itemgetter(f'{v}_x', f'{v}_y', f'{v}_z') for v in vectors)
    for type_name, vectors in SIX_VECTOR_FIELDS.items()
}


def decode_stamped_vectors(type_name: str, data: bytes, reader: MessageReader | None = None) -> StampedVectors:
    """``data`` as a ``type_name`` of SIX_VECTOR_FIELDS; through ``reader`` (of that type) when given."""
    f = read_message(type_name, data) if reader is None else reader.read(data)
    linear, angular = _SIX_VECTOR_PICKS[type_name]
    return StampedVectors(f['stamp_ns'], f['frame_id'], linear(f), angular(f))


@dataclass(frozen=True)
class JointStates:
    """sensor_msgs/JointState as the controller reads it: names and positions."""

    stamp_ns: int
    names: tuple[str, ...]
    positions: tuple[float, ...]


def decode_joint_states(data: bytes, reader: MessageReader | None = None) -> JointStates:
    """``data`` as a JointState; through ``reader`` (of that type) when given."""
    f = read_message(layouts.JOINT_STATE, data) if reader is None else reader.read(data)
    return JointStates(f['stamp_ns'], f['name'], f['position'])


class Float64Array(NamedTuple):  # one per message: a tuple, not a frozen dataclass
    """std_msgs/Float64MultiArray: its dimensions' labels and its values."""

    labels: tuple[str, ...]
    values: tuple[float, ...]


def decode_float64_array(data: bytes, reader: MessageReader | None = None) -> Float64Array:
    """``data`` as a Float64MultiArray; through ``reader`` (of that type) when given."""
    f = read_message(layouts.FLOAT64_MULTI_ARRAY, data) if reader is None else reader.read(data)
    return Float64Array(tuple([dim[0] for dim in f['dims']]), f['data'])
