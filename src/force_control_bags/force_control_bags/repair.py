"""Repairing a bag whose writer died (SIGKILL, power loss): ``reindex`` rebuilds it from every
record that reads back intact, as ``ros2 bag reindex`` does for its own storage.
"""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path
from typing import Any

import yaml
from mcap.records import Channel, Message, Metadata, Schema
from mcap.stream_reader import StreamReader
from mcap.writer import CompressionType, Writer

from force_control_bags.format import (
    CHUNK_SIZE,
    LIBRARY,
    BagError,
    TimeSpan,
    TopicEntry,
    dump_yaml,
    metadata_dict,
    write_metadata_yaml,
)
from force_control_bags.reader import READ_ERRORS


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
        topics: dict[int, TopicEntry] = {}
        for cid, channel in channels.items():
            if channel.schema_id not in schema_ids:
                continue
            new_id = writer.register_channel(
                channel.topic, channel.message_encoding, schema_ids[channel.schema_id], dict(channel.metadata)
            )
            qos = _yaml_or(channel.metadata.get('offered_qos_profiles', '[]'), [])
            topics[cid] = TopicEntry(
                channel.topic, schemas[channel.schema_id].name, qos, channel.metadata.get('topic_type_hash', ''), new_id
            )
        times = TimeSpan()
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
        writer.add_metadata('rosbag2', {'serialized_metadata': dump_yaml(metadata)})
        writer.finish()  # type: ignore[no-untyped-call, unused-ignore]
    write_metadata_yaml(directory, metadata)
    return metadata
