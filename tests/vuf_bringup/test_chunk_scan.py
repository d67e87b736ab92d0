"""bag.chunk_scan against mcap's own SeekingReader (the oracle): the same messages in the same
order, both orders, any topic filter, on random files written by mcap's Writer."""
from __future__ import annotations

import io

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from mcap.data_stream import RecordBuilder
from mcap.reader import SeekingReader
from mcap.records import Chunk, ChunkIndex
from mcap.writer import CompressionType, Writer

from vuf_bringup.bag import chunk_scan

TOPICS = ["/a", "/b", "/c", "/d"]
message = st.tuples(st.integers(0, len(TOPICS) - 1), st.integers(0, 50), st.integers(0, 2**64 - 1),
                    st.integers(0, 2**32 - 1), st.binary(max_size=40))


def _file(messages, chunk_size: int, compression: CompressionType, schemaless: int) -> io.BytesIO:
    out = io.BytesIO()
    writer = Writer(out, chunk_size=chunk_size, compression=compression)
    writer.start(profile="ros2", library="test")
    schema = writer.register_schema(name="pkg/msg/T", encoding="ros2msg", data=b"float64 x")
    ids = [writer.register_channel(topic=t, message_encoding="cdr", schema_id=0 if i == schemaless else schema)
           for i, t in enumerate(TOPICS)]
    for topic, log_time, publish_time, sequence, data in messages:
        writer.add_message(channel_id=ids[topic], log_time=log_time, data=data, publish_time=publish_time,
                           sequence=sequence)
    writer.finish()
    out.seek(0)
    return out


def _key(item):
    schema, channel, m = item
    return (schema.id if schema else None, channel.id, channel.topic, m.channel_id, m.log_time, m.publish_time,
            m.sequence, bytes(m.data))


@settings(max_examples=120, deadline=None)
@given(st.lists(message, max_size=60), st.integers(64, 2000),
       st.sampled_from([CompressionType.ZSTD, CompressionType.LZ4, CompressionType.NONE]),
       st.integers(-1, len(TOPICS) - 1), st.one_of(st.none(), st.lists(st.sampled_from(TOPICS + ["/none"]))),
       st.booleans())
def test_the_same_messages_in_the_same_order_as_mcaps_reader(messages, chunk_size, compression, schemaless,
                                                             topics, ordered):
    # few distinct log times, so that ties across chunks and within one are common
    messages = [(t, log % 7, pub, seq, data) for t, log, pub, seq, data in messages]
    handle = _file(messages, chunk_size, compression, schemaless)
    reader = SeekingReader(handle)
    summary = reader.get_summary()
    if not summary.chunk_indexes:  # no message: mcap reads such a file linearly, we never call the scan
        assert not messages
        return
    expected = [_key(i) for i in reader.iter_messages(topics=topics, log_time_order=ordered)]
    got = [_key(i) for i in chunk_scan.iter_messages(handle, summary, topics, log_time_order=ordered)]
    assert got == expected
    if topics is None:
        assert len(got) == len(messages)


def _chunk_file(chunk: Chunk):
    builder = RecordBuilder()
    chunk.write(builder)
    data = builder.end()
    index = ChunkIndex(message_start_time=0, message_end_time=0, chunk_start_offset=0, chunk_length=len(data),
                       message_index_offsets={}, message_index_length=0, compression=chunk.compression,
                       compressed_size=len(chunk.data), uncompressed_size=chunk.uncompressed_size)
    return io.BytesIO(data), index


def test_unreadable_chunks_are_named():
    handle, index = _chunk_file(Chunk(message_start_time=0, message_end_time=0, uncompressed_size=3,
                                      uncompressed_crc=0, compression="brotli", data=b"abc"))
    with pytest.raises(chunk_scan.ChunkError, match="'brotli'"):
        chunk_scan.chunk_records(handle, index)
    handle, index = _chunk_file(Chunk(message_start_time=0, message_end_time=0, uncompressed_size=4,
                                      uncompressed_crc=0, compression="", data=b"abc"))
    with pytest.raises(chunk_scan.ChunkError, match="3 bytes after decompression, its header says 4"):
        chunk_scan.chunk_records(handle, index)
    # a message record whose length runs past the chunk's records
    record = bytes([0x05]) + (100).to_bytes(8, "little") + bytes(30)
    with pytest.raises(chunk_scan.ChunkError, match="runs past its end"):
        chunk_scan.messages_in(record, None, 0)
    with pytest.raises(chunk_scan.ChunkError, match="a message record of 4 bytes"):
        chunk_scan.messages_in(bytes([0x05]) + (4).to_bytes(8, "little") + bytes(4), None, 0)
    with pytest.raises(chunk_scan.ChunkError, match="cut at byte 0"):
        chunk_scan.messages_in(bytes(5), None, 0)
