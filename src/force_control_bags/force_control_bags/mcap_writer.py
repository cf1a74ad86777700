"""A chunked MCAP writer cheap enough per message for a 1 kHz graph.

The mcap library's ``Writer`` builds a record object per message and writes its seven fields
one by one: about 20 us of Python a message here, which a recorder of four 1 kHz topics pays
4000 times a second. ``McapWriter`` writes the same file - byte for byte what that Writer
writes for the same calls with its defaults (chunked, chunk CRCs, every index, statistics,
summary offsets, schemas and channels repeated in the summary, no data-section CRC; tested
so) - with one ``struct.pack`` per message into the open chunk and the message indexes kept
as flat lists. The format is the MCAP specification's (https://mcap.dev/spec); no ROS imports.
"""

from __future__ import annotations

import struct
import zlib
from collections.abc import Mapping
from typing import BinaryIO

MAGIC = b'\x89MCAP0\r\n'
HEADER, FOOTER, SCHEMA, CHANNEL, MESSAGE, CHUNK, MESSAGE_INDEX, CHUNK_INDEX = 1, 2, 3, 4, 5, 6, 7, 8
ATTACHMENT_INDEX, STATISTICS, METADATA, METADATA_INDEX, SUMMARY_OFFSET, DATA_END = 10, 11, 12, 13, 14, 15
COMPRESSIONS = ('', 'zstd', 'lz4')

_MESSAGE_HEAD = struct.Struct('<BQHIQQ')  # opcode, length, channel, sequence, log time, publish time


def _string(text: str) -> bytes:
    raw = text.encode()
    return struct.pack('<I', len(raw)) + raw


def _string_bytes(data: bytes) -> bytes:
    return struct.pack('<I', len(data)) + data


def _string_map(values: Mapping[str, str]) -> bytes:
    body = b''.join(_string(k) + _string(v) for k, v in values.items())
    return struct.pack('<I', len(body)) + body


def _record(opcode: int, body: bytes) -> bytes:
    return struct.pack('<BQ', opcode, len(body)) + body


def _compress(kind: str, data: bytes) -> bytes:
    if kind == 'zstd':
        import zstandard

        return bytes(zstandard.compress(data))
    if kind == 'lz4':
        import lz4.frame

        return bytes(lz4.frame.compress(data))
    return data


class McapWriter:
    """Writes one MCAP stream: ``start()``, registrations and messages, ``finish()``.

    ``compression``: '' (none), 'zstd' or 'lz4', per chunk; a chunk closes once its records
    exceed ``chunk_size`` bytes. Times are integer ns. The stream is written as records are
    complete; ``finish()`` writes the summary and the footer but does not close the stream.
    """

    def __init__(self, stream: BinaryIO, chunk_size: int, compression: str = '') -> None:
        if compression not in COMPRESSIONS:
            msg = f'compression {compression!r} is not one of none, zstd, lz4'
            raise ValueError(msg)
        self._stream = stream
        self._chunk_size = chunk_size
        self._compression = compression
        self._schemas: list[bytes] = []  # the records, for the summary
        self._channels: list[bytes] = []
        self._chunk_indexes: list[bytes] = []
        self._metadata_indexes: list[bytes] = []
        self._channel_counts: dict[int, int] = {}
        self._message_count = 0
        self._metadata_count = 0
        self._start_ns = 0
        self._end_ns = 0
        self._chunk = bytearray()
        self._chunk_messages = 0
        self._chunk_start_ns = 0
        self._chunk_end_ns = 0
        self._indexes: dict[int, list[int]] = {}  # channel: log time, offset, log time, offset, ...

    def start(self, profile: str, library: str) -> None:
        self._stream.write(MAGIC + _record(HEADER, _string(profile) + _string(library)))

    def register_schema(self, name: str, encoding: str, data: bytes) -> int:
        """A new schema's id (1, 2, ...)."""
        schema_id = len(self._schemas) + 1
        record = _record(SCHEMA, struct.pack('<H', schema_id) + _string(name) + _string(encoding) + _string_bytes(data))
        self._schemas.append(record)
        self._into_chunk(record)
        return schema_id

    def register_channel(self, topic: str, message_encoding: str, schema_id: int, metadata: Mapping[str, str]) -> int:
        """A new channel's id (1, 2, ...)."""
        channel_id = len(self._channels) + 1
        body = struct.pack('<HH', channel_id, schema_id) + _string(topic) + _string(message_encoding)
        record = _record(CHANNEL, body + _string_map(metadata))
        self._channels.append(record)
        self._into_chunk(record)
        return channel_id

    def add_message(
        self, channel_id: int, log_time_ns: int, data: bytes, publish_time_ns: int, sequence: int = 0
    ) -> None:
        """One message record into the open chunk (the file's time span follows from its chunks')."""
        self._message_count += 1
        self._channel_counts[channel_id] = self._channel_counts.get(channel_id, 0) + 1
        if self._chunk_messages == 0:
            self._chunk_start_ns = log_time_ns
        elif log_time_ns < self._chunk_start_ns:
            self._chunk_start_ns = log_time_ns
        if log_time_ns > self._chunk_end_ns:
            self._chunk_end_ns = log_time_ns
        self._chunk_messages += 1
        chunk = self._chunk
        index = self._indexes.get(channel_id)
        if index is None:
            index = self._indexes[channel_id] = []
        index += (log_time_ns, len(chunk))
        chunk += _MESSAGE_HEAD.pack(MESSAGE, 22 + len(data), channel_id, sequence, log_time_ns, publish_time_ns)
        chunk += data
        if len(chunk) > self._chunk_size:
            self._close_chunk()

    def add_metadata(self, name: str, values: Mapping[str, str]) -> None:
        """A metadata record, after the open chunk's records so far."""
        offset = self._stream.tell()
        record = _record(METADATA, _string(name) + _string_map(values))
        self._stream.write(record)
        self._metadata_count += 1
        self._metadata_indexes.append(_record(METADATA_INDEX, struct.pack('<QQ', offset, len(record)) + _string(name)))

    def finish(self) -> None:
        """Close the open chunk; write the data end, the summary and the footer."""
        self._close_chunk()
        self._stream.write(_record(DATA_END, struct.pack('<I', 0)))
        summary_start = self._stream.tell()
        statistics = struct.pack(
            '<QHIIIIQQ',
            self._message_count,
            len(self._schemas),
            len(self._channels),
            0,  # attachments
            self._metadata_count,
            len(self._chunk_indexes),
            self._start_ns,
            self._end_ns,
        )
        counts = b''.join(struct.pack('<HQ', c, n) for c, n in self._channel_counts.items())
        groups = [
            (SCHEMA, b''.join(self._schemas)),
            (CHANNEL, b''.join(self._channels)),
            (STATISTICS, _record(STATISTICS, statistics + struct.pack('<I', len(counts)) + counts)),
            (CHUNK_INDEX, b''.join(self._chunk_indexes)),
            (ATTACHMENT_INDEX, b''),
            (METADATA_INDEX, b''.join(self._metadata_indexes)),
        ]
        summary = bytearray()
        offsets = bytearray()
        for opcode, group in groups:
            offsets += _record(SUMMARY_OFFSET, struct.pack('<BQQ', opcode, summary_start + len(summary), len(group)))
            summary += group
        summary_offset_start = summary_start + len(summary)
        summary += offsets
        footer = struct.pack('<BQQQ', FOOTER, 20, summary_start, summary_offset_start)
        crc = zlib.crc32(footer, zlib.crc32(summary))
        self._stream.write(bytes(summary) + footer + struct.pack('<I', crc) + MAGIC)

    def _into_chunk(self, record: bytes) -> None:
        self._chunk += record
        if len(self._chunk) > self._chunk_size:
            self._close_chunk()

    def _close_chunk(self) -> None:
        """Write the open chunk (if it holds a message) and its message indexes."""
        if self._chunk_messages == 0:
            return
        records = bytes(self._chunk)
        data = _compress(self._compression, records)
        times = struct.pack('<QQQI', self._chunk_start_ns, self._chunk_end_ns, len(records), zlib.crc32(records))
        chunk = _record(CHUNK, times + _string(self._compression) + struct.pack('<Q', len(data)) + data)
        chunk_offset = self._stream.tell()
        first = not self._chunk_indexes
        self._start_ns = self._chunk_start_ns if first else min(self._start_ns, self._chunk_start_ns)
        self._end_ns = max(self._end_ns, self._chunk_end_ns)
        indexes = bytearray()
        index_offsets = bytearray()
        for channel_id, entries in self._indexes.items():
            index_offsets += struct.pack('<HQ', channel_id, chunk_offset + len(chunk) + len(indexes))
            pairs = struct.pack(f'<{len(entries)}Q', *entries)
            indexes += _record(MESSAGE_INDEX, struct.pack('<HI', channel_id, len(pairs)) + pairs)
        self._stream.write(chunk + indexes)
        self._chunk_indexes.append(
            _record(
                CHUNK_INDEX,
                struct.pack('<QQQQ', self._chunk_start_ns, self._chunk_end_ns, chunk_offset, len(chunk))
                + struct.pack('<I', len(index_offsets))
                + index_offsets
                + struct.pack('<Q', len(indexes))
                + _string(self._compression)
                + struct.pack('<QQ', len(data), len(records)),
            )
        )
        self._chunk = bytearray()
        self._chunk_messages = 0
        self._chunk_start_ns = self._chunk_end_ns = 0
        self._indexes = {}
