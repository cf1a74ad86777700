"""rosbag2 (Jazzy) MCAP bags, written and read without ROS: the format ``ros2 bag record -s mcap`` uses.

A bag is a directory ``NAME/`` with ``metadata.yaml`` (version 9) and ``NAME_0.mcap``:
profile ``ros2``; one ``ros2msg`` schema per type (the .msg text plus its dependencies); one
``cdr`` channel per topic with ``offered_qos_profiles`` and ``topic_type_hash`` metadata;
messages with log time = receive time and publish time = source time, in chunks with message
indexes and a summary; a ``rosbag2`` metadata record holding the bag's metadata. The
payloads are stored exactly as they arrived (CDR bytes; nothing is deserialised).

``reindex`` rebuilds a bag whose writer died (SIGKILL, power loss) from every record that
reads back intact, as ``ros2 bag reindex`` does for its own storage.
"""

from __future__ import annotations

import contextlib
import os
import struct
import zlib
from collections.abc import Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, BinaryIO

import numpy as np
import numpy.typing as npt
import yaml
from mcap.exceptions import McapError
from mcap.reader import make_reader
from mcap.records import Channel, Message, Metadata, Schema
from mcap.stream_reader import StreamReader
from mcap.writer import CompressionType, Writer

from force_control.bags.msgdefs import definition
from force_control.errors import ForceControlError

BAG_VERSION = 9
ROS_DISTRO = 'jazzy'
CHUNK_SIZE = 786432  # rosbag2_storage_mcap's default
LIBRARY = 'force_control bag_recorder (mcap-python)'
INFINITE = {'sec': 9223372036, 'nsec': 854775807}
NO_MESSAGES_START = 9223372036854775807


class BagError(ForceControlError):
    """Not a bag, a damaged bag, or a bag without what was asked of it."""


def qos_profile(
    *,
    history: str = 'keep_last',
    depth: int = 10,
    reliability: str = 'reliable',
    durability: str = 'volatile',
    deadline: Mapping[str, int] = INFINITE,
    lifespan: Mapping[str, int] = INFINITE,
    liveliness: str = 'automatic',
    liveliness_lease_duration: Mapping[str, int] = INFINITE,
    avoid_ros_namespace_conventions: bool = False,
) -> dict[str, Any]:
    """One offered QoS profile in rosbag2's version 9 form (string enums, {sec, nsec} times)."""
    return {
        'history': history,
        'depth': depth,
        'reliability': reliability,
        'durability': durability,
        'deadline': dict(deadline),
        'lifespan': dict(lifespan),
        'liveliness': liveliness,
        'liveliness_lease_duration': dict(liveliness_lease_duration),
        'avoid_ros_namespace_conventions': avoid_ros_namespace_conventions,
    }


def _dump(data: Any) -> str:
    return yaml.safe_dump(data, sort_keys=False, default_flow_style=False)


@dataclass
class _Topic:
    name: str
    type_name: str
    qos: list[dict[str, Any]]
    type_hash: str
    channel_id: int
    count: int = 0


@dataclass
class _Times:
    first: int = NO_MESSAGES_START
    last: int = 0
    count: int = 0

    def add(self, log_time: int) -> None:
        self.first = min(self.first, log_time)
        self.last = max(self.last, log_time)
        self.count += 1

    @property
    def duration(self) -> int:
        return self.last - self.first if self.count else 0


def metadata_dict(name: str, topics: Iterable[_Topic], times: _Times, custom_data: Mapping[str, str]) -> dict[str, Any]:
    """The bag's metadata in rosbag2 version 9 layout (without the top-level key)."""
    file_name = f'{name}_0.mcap'
    start = {'nanoseconds_since_epoch': times.first}
    duration = {'nanoseconds': times.duration}
    return {
        'version': BAG_VERSION,
        'storage_identifier': 'mcap',
        'duration': duration,
        'starting_time': start,
        'message_count': times.count,
        'topics_with_message_count': [
            {
                'topic_metadata': {
                    'name': t.name,
                    'type': t.type_name,
                    'serialization_format': 'cdr',
                    'offered_qos_profiles': t.qos,
                    'type_description_hash': t.type_hash,
                },
                'message_count': t.count,
            }
            for t in topics
        ],
        'compression_format': '',
        'compression_mode': '',
        'relative_file_paths': [file_name],
        'files': [
            {'path': file_name, 'starting_time': dict(start), 'duration': dict(duration), 'message_count': times.count}
        ],
        'custom_data': dict(custom_data),
        'ros_distro': ROS_DISTRO,
    }


class BagWriter:
    """Writes one bag directory; ``close()`` finishes the MCAP and writes metadata.yaml.

    A write that fails (the disk full, the file system gone) raises BagError and ends the
    bag there: ``failure`` says why, later writes are refused, and ``close()`` closes the file
    as it is - every chunk already on disk is recoverable with :func:`reindex`.
    """

    def __init__(self, directory: Path, chunk_size: int = CHUNK_SIZE, compression: str = 'none') -> None:
        kinds = {'none': CompressionType.NONE, 'zstd': CompressionType.ZSTD, 'lz4': CompressionType.LZ4}
        if compression not in kinds:
            msg = f'compression {compression!r} is not one of {", ".join(kinds)}'
            raise BagError(msg)
        if directory.exists():
            msg = f'{directory} exists already; bags are never overwritten'
            raise BagError(msg)
        directory.mkdir(parents=True)
        self.directory = directory
        self.name = directory.name
        self.mcap_path = directory / f'{self.name}_0.mcap'
        self._file: BinaryIO = open(self.mcap_path, 'wb')
        self._writer = Writer(self._file, chunk_size=chunk_size, compression=kinds[compression])
        self._writer.start(profile='ros2', library=LIBRARY)
        self._topics: dict[str, _Topic] = {}
        self._schemas: dict[str, int] = {}
        self._times = _Times()
        self._custom: dict[str, str] = {}
        self._closed = False
        self.failure: str | None = None
        self._writer.add_metadata('rosbag2', {'serialized_metadata': _dump(self._metadata())})

    def _metadata(self) -> dict[str, Any]:
        return metadata_dict(self.name, self._topics.values(), self._times, self._custom)

    @property
    def topics(self) -> list[str]:
        return list(self._topics)

    def counts(self) -> dict[str, int]:
        return {name: topic.count for name, topic in self._topics.items()}

    def add_topic(self, name: str, type_name: str, qos: Sequence[Mapping[str, Any]], type_hash: str = '') -> None:
        """Register a topic (its schema comes from the installed message definition).

        ``type_hash`` is the publishers' RIHS01 hash when discovery gave one; otherwise the
        installed definition's.
        """
        if name in self._topics:
            return
        message = definition(type_name)
        topic_hash = type_hash or message.type_hash
        profiles = [dict(p) for p in qos]
        with self._writing():
            schema_id = self._schemas.get(message.type_name)
            if schema_id is None:
                schema_id = self._writer.register_schema(
                    message.type_name, 'ros2msg', message.schema_text.encode('utf-8')
                )
                self._schemas[message.type_name] = schema_id
            channel = self._writer.register_channel(
                name,
                'cdr',
                schema_id,
                {
                    'offered_qos_profiles': _dump(profiles).rstrip('\n') if profiles else '[]',
                    'topic_type_hash': topic_hash,
                },
            )
        self._topics[name] = _Topic(name, message.type_name, profiles, topic_hash, channel)

    def write(self, topic: str, data: bytes, log_time_ns: int, publish_time_ns: int) -> None:
        """Append one serialised message (CDR bytes as received)."""
        entry = self._topics[topic]
        with self._writing():
            self._writer.add_message(
                entry.channel_id, log_time=log_time_ns, data=data, publish_time=publish_time_ns, sequence=0
            )
        entry.count += 1
        self._times.add(log_time_ns)

    def set_custom_data(self, key: str, value: str) -> None:
        self._custom[key] = value

    def add_metadata(self, name: str, data: Mapping[str, str]) -> None:
        with self._writing():
            self._writer.add_metadata(name, dict(data))

    @contextlib.contextmanager
    def _writing(self) -> Iterator[None]:
        """Refuse to write to a bag that has ended; turn a failed write into BagError, once,
        and end the bag there."""
        if self.failure is not None:
            raise BagError(self.failure)
        try:
            yield
        except OSError as exc:
            self.failure = (
                f'{self.mcap_path}: cannot write ({exc.strerror or exc}); the bag ends at its last '
                f'chunk on disk: `force_bag reindex {self.directory}` recovers it'
            )
            with contextlib.suppress(OSError):  # the same error again, from what is still buffered
                self._file.close()
            raise BagError(self.failure) from None

    def close(self) -> dict[str, Any]:
        """Finish the MCAP (summary, indexes) and write metadata.yaml; returns the metadata."""
        metadata = self._metadata()
        if self._closed or self.failure is not None:
            self._closed = True
            return metadata
        self._closed = True
        with self._writing():
            self._writer.add_metadata('rosbag2', {'serialized_metadata': _dump(metadata)})
            self._writer.finish()  # type: ignore[no-untyped-call, unused-ignore]
            self._file.flush()
            os.fsync(self._file.fileno())
            self._file.close()
            write_metadata_yaml(self.directory, metadata)
        return metadata


def write_metadata_yaml(directory: Path, metadata: Mapping[str, Any]) -> None:
    text = _dump({'rosbag2_bagfile_information': dict(metadata)})
    temporary = directory / 'metadata.yaml.tmp'
    temporary.write_text(text, encoding='utf-8')
    temporary.replace(directory / 'metadata.yaml')


# -- reading -------------------------------------------------------------------------------------


@dataclass(frozen=True)
class TopicInfo:
    name: str
    type_name: str
    count: int
    qos: list[dict[str, Any]]
    type_hash: str


@dataclass
class Bag:
    """An opened bag: its metadata and the path of its MCAP file."""

    directory: Path
    mcap_path: Path
    metadata: dict[str, Any]
    topics: dict[str, TopicInfo] = field(default_factory=dict)

    @property
    def start_ns(self) -> int:
        return int(self.metadata['starting_time']['nanoseconds_since_epoch'])

    @property
    def duration_ns(self) -> int:
        return int(self.metadata['duration']['nanoseconds'])

    @property
    def message_count(self) -> int:
        return int(self.metadata['message_count'])

    def run_parameters(self) -> dict[str, dict[str, Any]]:
        """The recorded parameters of every node, from custom_data ``parameters/<node>``."""
        out: dict[str, dict[str, Any]] = {}
        for key, value in (self.metadata.get('custom_data') or {}).items():
            if isinstance(key, str) and key.startswith('parameters/'):
                values = yaml.safe_load(value) if isinstance(value, str) else None
                out[key.split('/', 1)[1]] = values if isinstance(values, dict) else {}
        return out


def open_bag(path: Path) -> Bag:
    """Open a bag directory (or its .mcap file) and check that it is one."""
    path = Path(path)
    directory = path.parent if path.suffix == '.mcap' else path
    if not directory.is_dir():
        msg = f'{path}: no such bag directory'
        raise BagError(msg)
    metadata_path = directory / 'metadata.yaml'
    if not metadata_path.is_file():
        msg = f'{directory}: not a bag (no metadata.yaml; if its recorder died, run `force_bag reindex {directory}`)'
        raise BagError(msg)
    try:
        tree = yaml.safe_load(metadata_path.read_text(encoding='utf-8'))
        metadata = tree['rosbag2_bagfile_information']
        files = metadata['relative_file_paths']
        storage = metadata.get('storage_identifier')
    except (yaml.YAMLError, TypeError, KeyError, AttributeError, UnicodeDecodeError) as exc:
        msg = f'{metadata_path}: not rosbag2 metadata ({type(exc).__name__})'
        raise BagError(msg) from None
    if storage != 'mcap' or not isinstance(files, list) or len(files) != 1 or not isinstance(files[0], str):
        msg = f'{directory}: only single-file MCAP bags are supported (storage {storage!r}, files {files!r})'
        raise BagError(msg)
    mcap_path = directory / Path(files[0]).name
    if not mcap_path.is_file():
        msg = f'{directory}: its data file {files[0]} is missing'
        raise BagError(msg)
    try:
        topics = _topics(metadata)
        bag = Bag(directory, mcap_path, metadata, topics)
        _ = (bag.start_ns, bag.duration_ns, bag.message_count, bag.run_parameters())  # each must read
    except (yaml.YAMLError, TypeError, KeyError, ValueError, AttributeError, OverflowError) as exc:
        msg = f'{metadata_path}: not rosbag2 metadata ({type(exc).__name__}: {exc})'.replace('\n', ' ')
        raise BagError(msg) from None
    return bag


def _topics(metadata: Mapping[str, Any]) -> dict[str, TopicInfo]:
    """The topics_with_message_count of rosbag2 metadata; TypeError/KeyError/ValueError if malformed."""
    topics = {}
    for entry in metadata.get('topics_with_message_count') or []:
        meta = entry['topic_metadata']
        qos = meta.get('offered_qos_profiles') or []
        if isinstance(qos, str):  # version <= 8 stored the list as a YAML string
            qos = yaml.safe_load(qos) or []
        name, type_name, type_hash = meta['name'], meta['type'], meta.get('type_description_hash', '')
        count = entry['message_count']
        if not all(isinstance(v, str) for v in (name, type_name, type_hash)) or not isinstance(qos, list):
            msg = f'topic {name!r}: name, type and hash must be text and the QoS a list'
            raise TypeError(msg)
        if isinstance(count, bool) or not isinstance(count, int) or count < 0:
            msg = f'topic {name!r}: message_count {count!r} is not a count'
            raise ValueError(msg)
        topics[name] = TopicInfo(name, type_name, count, qos, type_hash)
    return topics


@dataclass
class TopicData:
    """Every message of one topic: receive times, source times, CDR payloads."""

    log_time_ns: list[int] = field(default_factory=list)
    publish_time_ns: list[int] = field(default_factory=list)
    payloads: list[bytes] = field(default_factory=list)


# What reading a damaged MCAP raises: the mcap library's own errors, and what a corrupt length
# or offset makes of its parsing (a huge allocation, a short unpack, a bad index).
READ_ERRORS = (McapError, ValueError, EOFError, KeyError, IndexError, struct.error, MemoryError, OverflowError)


def read_topics(bag: Bag, topics: Iterable[str] | None = None, validate_crcs: bool = True) -> dict[str, TopicData]:
    """The raw messages of ``topics`` (all if None), in log-time order; CRCs are checked."""
    wanted = None if topics is None else set(topics)
    if wanted is not None:
        _require_topics(bag, wanted)
    out: dict[str, TopicData] = {name: TopicData() for name in (wanted or bag.topics)}
    checked: set[int] = set()
    try:
        with open(bag.mcap_path, 'rb') as stream:
            reader = make_reader(stream, validate_crcs=validate_crcs)
            for schema, channel, message in reader.iter_messages(topics=None if wanted is None else sorted(wanted)):
                data = out.get(channel.topic)
                if data is None:
                    continue
                if channel.id not in checked:
                    _check_channel(bag, channel, schema)
                    checked.add(channel.id)
                data.log_time_ns.append(message.log_time)
                data.publish_time_ns.append(message.publish_time)
                data.payloads.append(message.data)
    except (*READ_ERRORS, OSError) as exc:
        raise _damaged(bag, exc) from None
    return out


def _require_topics(bag: Bag, topics: Iterable[str]) -> None:
    """BagError naming the first of ``topics`` the bag does not have, and those it has."""
    unknown = sorted(set(topics) - set(bag.topics))
    if unknown:
        msg = f'{bag.directory}: no topic {unknown[0]!r} in the bag (it has {", ".join(sorted(bag.topics))})'
        raise BagError(msg)


def _damaged(bag: Bag, exc: Exception) -> BagError:
    """The one-line BagError for a bag that failed to read, with the way to recover it."""
    return BagError(f'{bag.mcap_path}: damaged MCAP ({exc}); try `force_bag reindex {bag.directory}`'.splitlines()[0])


def _check_channel(bag: Bag, channel: Channel, schema: Schema | None) -> None:
    """BagError unless ``channel`` carries CDR messages of the type the bag's metadata gives its topic:
    a data file from elsewhere must not be read (or replayed) as this bag's messages."""
    expected = bag.topics[channel.topic].type_name
    if not (
        channel.message_encoding == 'cdr'
        and schema is not None
        and schema.name == expected
        and schema.encoding in ('ros2msg', 'ros2idl')
    ):
        msg = (
            f'{bag.mcap_path}: topic {channel.topic} holds {channel.message_encoding!r} messages of schema '
            f'{None if schema is None else (schema.name, schema.encoding)!r}, not CDR {expected}: '
            "a data file that is not this bag's"
        )
        raise BagError(msg)


def _records(path: Path) -> Iterator[Any]:
    """Every record of an MCAP file that reads back intact, in file order (stops at damage)."""
    with open(path, 'rb') as stream:
        reader = StreamReader(stream, validate_crcs=True)
        try:
            yield from reader.records
        except READ_ERRORS as exc:
            _ = exc  # the rest of the file is damaged or missing: what came before is kept


def _yaml_or(text: object, default: Any) -> Any:
    """``text`` parsed as YAML if it parses to the type of ``default``, else ``default``
    (records outside the CRC-checked chunks of a damaged file can hold anything)."""
    try:
        value = yaml.safe_load(text) if isinstance(text, str) else None
    except yaml.YAMLError:
        return default
    return value if isinstance(value, type(default)) else default


def reindex(directory: Path) -> dict[str, Any]:
    """Rebuild ``directory``'s MCAP and metadata.yaml from its intact records.

    Used after a recorder was killed: the last, unfinished chunk is lost, everything before it
    is kept. The damaged file is kept as ``<name>_0.mcap.damaged``. Returns the new metadata.
    """
    directory = Path(directory)
    candidates = sorted(p for p in directory.glob('*.mcap') if p.is_file())
    if not candidates:
        msg = f'{directory}: no .mcap file to reindex'
        raise BagError(msg)
    source = candidates[0]
    name = directory.name
    schemas: dict[int, Schema] = {}
    channels: dict[int, Channel] = {}
    messages: list[Message] = []
    custom: dict[str, str] = {}
    extra_metadata: list[Metadata] = []
    for record in _records(source):
        if isinstance(record, Schema):
            schemas[record.id] = record
        elif isinstance(record, Channel):
            channels[record.id] = record
        elif isinstance(record, Message):
            messages.append(record)
        elif isinstance(record, Metadata):
            if record.name == 'rosbag2':
                previous = _yaml_or(record.metadata.get('serialized_metadata'), {})
                custom.update({str(k): str(v) for k, v in _yaml_or(previous.get('custom_data'), {}).items()})
            else:
                extra_metadata.append(record)
                if record.name.startswith('parameters/') and 'yaml' in record.metadata:
                    custom[record.name] = record.metadata['yaml']  # the recorder's run parameters
    if not channels:
        msg = f'{source}: no intact MCAP records of any topic in it: nothing to recover'
        raise BagError(msg)
    damaged = source.with_name(source.name + '.damaged')
    source.replace(damaged)
    target = directory / f'{name}_0.mcap'
    with open(target, 'wb') as stream:
        writer = Writer(stream, chunk_size=CHUNK_SIZE, compression=CompressionType.NONE)
        writer.start(profile='ros2', library=LIBRARY)
        schema_ids = {sid: writer.register_schema(s.name, s.encoding, s.data) for sid, s in schemas.items()}
        topics: dict[int, _Topic] = {}
        for cid, channel in channels.items():
            if channel.schema_id not in schema_ids:
                continue
            new_id = writer.register_channel(
                channel.topic, channel.message_encoding, schema_ids[channel.schema_id], dict(channel.metadata)
            )
            qos = _yaml_or(channel.metadata.get('offered_qos_profiles', '[]'), [])
            topics[cid] = _Topic(
                channel.topic, schemas[channel.schema_id].name, qos, channel.metadata.get('topic_type_hash', ''), new_id
            )
        times = _Times()
        for message in sorted(messages, key=lambda m: m.log_time):
            topic = topics.get(message.channel_id)
            if topic is None:
                continue
            writer.add_message(
                topic.channel_id,
                log_time=message.log_time,
                data=message.data,
                publish_time=message.publish_time,
                sequence=message.sequence,
            )
            topic.count += 1
            times.add(message.log_time)
        for record in extra_metadata:
            writer.add_metadata(record.name, dict(record.metadata))
        metadata = metadata_dict(name, topics.values(), times, custom)
        writer.add_metadata('rosbag2', {'serialized_metadata': _dump(metadata)})
        writer.finish()  # type: ignore[no-untyped-call, unused-ignore]
    write_metadata_yaml(directory, metadata)
    return metadata


# -- fast reading: one buffer per topic ------------------------------------------------------------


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
    _require_topics(bag, wanted)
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
                    _check_channel(bag, channel, summary.schemas.get(channel.schema_id))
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
        raise _damaged(bag, exc) from None
    if chunks or not yielded:
        try:
            piece = _piece(chunks, parts)
        except _DamageError as exc:
            raise _damaged(bag, exc) from None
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
