"""The recorder's MCAP writer writes exactly the file the mcap library's Writer writes for the
same calls (its defaults: chunked, CRCs, every index, statistics, summary offsets), whatever
the messages, chunk size and compression, and the mcap reader reads it back with CRCs checked."""

from __future__ import annotations

import io

from hypothesis import given, settings
from hypothesis import strategies as st
from mcap.reader import make_reader
from mcap.writer import CompressionType, Writer

from force_control_bags.mcap_writer import McapWriter

COMPRESSION = {'': CompressionType.NONE, 'zstd': CompressionType.ZSTD, 'lz4': CompressionType.LZ4}

# (channel index, log time, publish time, payload), with metadata records between some.
messages = st.lists(
    st.tuples(
        st.integers(0, 2),
        st.integers(0, 2**63 - 1),
        st.integers(0, 2**63 - 1),
        st.binary(max_size=200),
        st.booleans(),
    ),
    max_size=60,
)


def write_both(
    chunk_size: int, compression: str, items: list[tuple[int, int, int, bytes, bool]]
) -> tuple[bytes, bytes]:
    ours, theirs = io.BytesIO(), io.BytesIO()
    mine = McapWriter(ours, chunk_size, compression)
    library = Writer(theirs, chunk_size=chunk_size, compression=COMPRESSION[compression])
    mine.start('ros2', 'test 1.0')
    library.start(profile='ros2', library='test 1.0')
    channels: list[tuple[int, ...]] = []
    for writer in (mine, library):
        ids = []
        for topic in ('/a', '/b', '/c'):
            schema = writer.register_schema(f'pkg/msg/T{topic[1]}', 'ros2msg', f'float64 x  # {topic}'.encode())
            ids.append(writer.register_channel(topic, 'cdr', schema, {'offered_qos_profiles': '[]', 'k': topic}))
        channels.append(tuple(ids))
    mine.add_metadata('rosbag2', {'serialized_metadata': 'first'})
    library.add_metadata('rosbag2', {'serialized_metadata': 'first'})
    for channel, log_ns, publish_ns, data, metadata in items:
        mine.add_message(channels[0][channel], log_ns, data, publish_ns)
        library.add_message(channels[1][channel], log_time=log_ns, data=data, publish_time=publish_ns, sequence=0)
        if metadata:
            mine.add_metadata('note', {'at': str(log_ns)})
            library.add_metadata('note', {'at': str(log_ns)})
    mine.finish()
    library.finish()
    return ours.getvalue(), theirs.getvalue()


@settings(max_examples=60, deadline=None)
@given(messages, st.sampled_from([64, 300, 1024 * 1024]), st.sampled_from(['', 'zstd', 'lz4']))
def test_the_file_is_the_mcap_librarys_byte_for_byte(items, chunk_size, compression) -> None:
    ours, theirs = write_both(chunk_size, compression, items)
    assert ours == theirs


def test_the_mcap_reader_reads_every_message_back_with_crcs_checked() -> None:
    items = [(i % 3, 1_000_000 * i, 1_000_000 * i + 7, bytes([i % 256]) * (i % 50), i % 17 == 0) for i in range(3000)]
    ours, _ = write_both(4096, '', items)
    reader = make_reader(io.BytesIO(ours), validate_crcs=True)
    read = [
        (channel.topic, message.log_time, message.publish_time, message.data)
        for _, channel, message in reader.iter_messages()
    ]
    assert read == [('/' + 'abc'[c], log, pub, data) for c, log, pub, data, _ in items]
    summary = reader.get_summary()
    assert summary is not None and summary.statistics is not None
    assert summary.statistics.message_count == 3000 and len(summary.chunk_indexes) > 10
