"""The fast path of the vectorised decoder: a topic's message payloads gathered chunk by chunk.

A hand-written reader of MCAP chunks and their message indexes (the mcap library yields one
message object at a time, which costs more than the decoding): the payloads of one topic end
up in one byte buffer with an offset array, ready for ``force_control_bags.decode``.
"""

from __future__ import annotations

import struct
import zlib
from collections.abc import Iterable, Iterator
from dataclasses import dataclass
from typing import Any, BinaryIO

import numpy as np
import numpy.typing as npt
from mcap.reader import make_reader

from force_control_bags.format import BagError
from force_control_bags.reader import READ_ERRORS, Bag, check_channel, damaged, require_topics


@dataclass(frozen=True)
class TopicBuffer:
    """Every message of one topic as one byte buffer with per-message start/end offsets."""

    buffer: npt.NDArray[np.uint8]
    starts: npt.NDArray[np.int64]
    ends: npt.NDArray[np.int64]
    log_time_ns: npt.NDArray[np.int64]

    def __len__(self) -> int:
        return int(self.starts.size)


_MESSAGE_HEADER = 1 + 8 + 2 + 4 + 8 + 8  # opcode, length, channel, sequence, log time, publish time


class _DamageError(Exception):
    """Raised inside the fast reader; reported as a damaged MCAP."""


def _decompress(kind: str, data: bytes, size: int) -> bytes:
    if kind == '':
        return data
    if kind == 'zstd':
        import zstandard

        return zstandard.ZstdDecompressor().decompress(data, max_output_size=size)
    if kind == 'lz4':
        import lz4.frame

        return bytes(lz4.frame.decompress(data))
    msg = f'unsupported chunk compression {kind!r}'
    raise BagError(msg)


def read_topic_buffers(bag: Bag, topics: Iterable[str]) -> dict[str, TopicBuffer]:
    """The messages of ``topics`` without a Python object per message (chunk CRCs checked).

    Uses the summary's chunk indexes and each chunk's message index: the chunk's records are
    read and CRC-checked once, and message offsets come from the index as arrays.
    """
    return next(iter_topic_buffers(bag, topics, chunks_per_piece=None))


def iter_topic_buffers(
    bag: Bag, topics: Iterable[str], chunks_per_piece: int | None = 256
) -> Iterator[dict[str, TopicBuffer]]:
    """``read_topic_buffers`` in pieces of at most ``chunks_per_piece`` chunks (None: one piece),
    in file order, so that a bag larger than memory can be analysed piece by piece.

    Each piece holds the messages of its chunks in log-time order; a recorder writes as
    messages arrive, so the pieces follow one another in log time too. A bag whose chunks
    hold none of ``topics`` yields one piece of empty topics.
    """
    wanted = list(topics)
    require_topics(bag, wanted)
    yielded = False
    try:
        with open(bag.mcap_path, 'rb') as stream:
            summary = make_reader(stream).get_summary()
            if summary is None or not summary.chunk_indexes:
                msg = f'{bag.mcap_path}: no chunk index (not finished?); try `force_bag reindex {bag.directory}`'
                raise BagError(msg)
            channels = {c.topic: c.id for c in summary.channels.values()}
            for channel in summary.channels.values():
                if channel.topic in wanted:
                    check_channel(bag, channel, summary.schemas.get(channel.schema_id))
            chunks: list[bytes] = []
            parts: dict[str, list[tuple[int, npt.NDArray[np.int64], npt.NDArray[np.int64]]]] = {t: [] for t in wanted}
            for index in summary.chunk_indexes:
                present = [t for t in wanted if channels.get(t) in index.message_index_offsets]
                if not present:
                    continue
                chunks.append(_chunk_records(stream, index))
                for topic in present:
                    offsets, times = _message_index(stream, index.message_index_offsets[channels[topic]])
                    parts[topic].append((len(chunks) - 1, offsets, times))
                if chunks_per_piece is not None and len(chunks) >= chunks_per_piece:
                    yield _piece(chunks, parts)
                    yielded = True
                    chunks, parts = [], {t: [] for t in wanted}
    except (_DamageError, *READ_ERRORS, OSError) as exc:
        raise damaged(bag, exc) from None
    if chunks or not yielded:
        try:
            piece = _piece(chunks, parts)
        except _DamageError as exc:
            raise damaged(bag, exc) from None
        yield piece


def _piece(
    chunks: list[bytes], parts: dict[str, list[tuple[int, npt.NDArray[np.int64], npt.NDArray[np.int64]]]]
) -> dict[str, TopicBuffer]:
    # One buffer for every chunk read, shared by all topics (each topic only keeps offsets).
    bases = np.cumsum([0] + [len(c) for c in chunks])
    buffer = np.frombuffer(b''.join(chunks), dtype=np.uint8)
    return {topic: _offsets(buffer, bases, entries) for topic, entries in parts.items()}


def _chunk_records(stream: BinaryIO, index: Any) -> bytes:
    stream.seek(index.chunk_start_offset)
    raw = stream.read(index.chunk_length)
    if len(raw) != index.chunk_length or raw[0] != 0x06:
        msg = f'chunk at byte {index.chunk_start_offset} is cut short or not a chunk'
        raise _DamageError(msg)
    position = 1 + 8 + 8 + 8 + 8
    crc = struct.unpack_from('<I', raw, position)[0]
    position += 4
    name_length = struct.unpack_from('<I', raw, position)[0]
    position += 4
    compression = raw[position : position + name_length].decode()
    position += name_length
    records_length = struct.unpack_from('<Q', raw, position)[0]
    position += 8
    records = _decompress(compression, raw[position : position + records_length], index.uncompressed_size)
    if crc and zlib.crc32(records) != crc:
        msg = f'chunk at byte {index.chunk_start_offset} fails its CRC check'
        raise _DamageError(msg)
    return records


def _message_index(stream: BinaryIO, offset: int) -> tuple[npt.NDArray[np.int64], npt.NDArray[np.int64]]:
    stream.seek(offset)
    head = stream.read(1 + 8 + 2 + 4)
    if len(head) != 15 or head[0] != 0x07:
        msg = f'message index at byte {offset} is damaged'
        raise _DamageError(msg)
    size = struct.unpack_from('<I', head, 11)[0]
    pairs = np.frombuffer(stream.read(size), dtype='<u8').reshape(-1, 2)
    return pairs[:, 1].astype(np.int64), pairs[:, 0].astype(np.int64)


def _offsets(
    buffer: npt.NDArray[np.uint8],
    bases: npt.NDArray[np.int64],
    entries: list[tuple[int, npt.NDArray[np.int64], npt.NDArray[np.int64]]],
) -> TopicBuffer:
    """A topic's message data offsets in the shared buffer, in log-time order."""
    if not entries:
        empty = np.zeros(0, dtype=np.int64)
        return TopicBuffer(buffer, empty, empty, empty)
    records = np.concatenate([bases[chunk] + offsets for chunk, offsets, _ in entries])
    times = np.concatenate([log_times for _, _, log_times in entries])
    if records.size and (records.min() < 0 or records.max() + _MESSAGE_HEADER > buffer.size):
        msg = 'a message index points outside its chunk'
        raise _DamageError(msg)
    lengths = buffer[records[:, None] + 1 + np.arange(8)].copy().view('<u8')[:, 0].astype(np.int64)
    if np.any(records + 1 + 8 + lengths > buffer.size) or np.any(lengths < _MESSAGE_HEADER - 9):
        msg = 'a message record runs past its chunk'
        raise _DamageError(msg)
    order = np.argsort(times, kind='stable')
    return TopicBuffer(buffer, (records + _MESSAGE_HEADER)[order], (records + 1 + 8 + lengths)[order], times[order])
