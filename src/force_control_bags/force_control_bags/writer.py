"""Writing a bag: the CDR bytes of each message exactly as they arrived (nothing is deserialised)."""

from __future__ import annotations

import contextlib
import os
from collections.abc import Iterator, Mapping, Sequence
from pathlib import Path
from typing import Any, BinaryIO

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
from force_control_bags.mcap_writer import McapWriter
from force_control_bags.msgdefs import definition


class BagWriter:
    """Writes one bag directory; ``close()`` finishes the MCAP and writes metadata.yaml.

    A write that fails (the disk full, the file system gone) raises BagError and ends the
    bag there: ``failure`` says why, later writes are refused, and ``close()`` closes the file
    as it is - every chunk already on disk is recoverable with :func:`reindex`.
    """

    def __init__(self, directory: Path, chunk_size: int = CHUNK_SIZE, compression: str = 'none') -> None:
        kinds = {'none': '', 'zstd': 'zstd', 'lz4': 'lz4'}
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
        self._writer = McapWriter(self._file, chunk_size, kinds[compression])
        self._writer.start(profile='ros2', library=LIBRARY)
        self._topics: dict[str, TopicEntry] = {}
        self._schemas: dict[str, int] = {}
        self._times = TimeSpan()
        self._custom: dict[str, str] = {}
        self._closed = False
        self.failure: str | None = None
        self._writer.add_metadata('rosbag2', {'serialized_metadata': dump_yaml(self._metadata())})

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
                    'offered_qos_profiles': dump_yaml(profiles).rstrip('\n') if profiles else '[]',
                    'topic_type_hash': topic_hash,
                },
            )
        self._topics[name] = TopicEntry(name, message.type_name, profiles, topic_hash, channel)

    def write(self, topic: str, data: bytes, log_time_ns: int, publish_time_ns: int) -> None:
        """Append one serialised message (CDR bytes as received)."""
        entry = self._topics[topic]
        if self.failure is not None:
            raise BagError(self.failure)
        try:  # not _writing(): a context manager per message costs more than the write
            self._writer.add_message(entry.channel_id, log_time_ns, data, publish_time_ns)
        except OSError as exc:
            raise self._failed(exc) from None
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
            raise self._failed(exc) from None

    def _failed(self, exc: OSError) -> BagError:
        """End the bag at a failed write: the error to raise."""
        self.failure = (
            f'{self.mcap_path}: cannot write ({exc.strerror or exc}); the bag ends at its last '
            f'chunk on disk: `force_bag reindex {self.directory}` recovers it'
        )
        with contextlib.suppress(OSError):  # the same error again, from what is still buffered
            self._file.close()
        return BagError(self.failure)

    def close(self) -> dict[str, Any]:
        """Finish the MCAP (summary, indexes) and write metadata.yaml; returns the metadata."""
        metadata = self._metadata()
        if self._closed or self.failure is not None:
            self._closed = True
            return metadata
        self._closed = True
        with self._writing():
            self._writer.add_metadata('rosbag2', {'serialized_metadata': dump_yaml(metadata)})
            self._writer.finish()
            self._file.flush()
            os.fsync(self._file.fileno())
            self._file.close()
            write_metadata_yaml(self.directory, metadata)
        return metadata
