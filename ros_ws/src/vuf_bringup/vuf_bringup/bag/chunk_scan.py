"""The messages of an indexed MCAP file, read chunk by chunk with `struct` instead of record objects.

mcap's `SeekingReader.iter_messages` parses every record of a chunk through its `ReadDataStream`
(five reads and a dataclass a message, ~8-10 µs: 1.0-1.3 s for the 125,000 messages of a 25 s
run's bag). A message record is a fixed 22-byte header and its data, so walking the decompressed
chunk with one `unpack_from` per record costs ~1 µs. The summary (schemas, channels, chunk
indexes) and each chunk's header still come from mcap; the order is mcap's, message for message:
log time, then chunk offset, then place in the chunk (`log_time_order`), or chunk after chunk in
the summary's order. tests/vuf_bringup/test_chunk_scan.py holds both orders to
`SeekingReader.iter_messages` on random files written by mcap's Writer.
"""
from __future__ import annotations

import heapq
import struct
from typing import BinaryIO, Dict, Iterator, List, Optional, Set, Tuple

from mcap.data_stream import ReadDataStream
from mcap.opcode import Opcode
from mcap.records import Channel, Chunk, ChunkIndex, Message, Schema
from mcap.summary import Summary

Raw = Tuple[Optional[Schema], Channel, Message]

_RECORD = struct.Struct("<BQ")  # opcode, length of the body
_MESSAGE = struct.Struct("<HIQQ")  # channel id, sequence, log time, publish time
_RECORD_PREFIX = 1 + 8  # a chunk record's opcode and length, before the Chunk fields


class ChunkError(ValueError):
    """A chunk that does not read (bad compression, sizes that disagree, a cut record)."""


def chunk_records(handle: BinaryIO, index: ChunkIndex) -> bytes:
    """The decompressed records of the chunk that `index` points at."""
    handle.seek(index.chunk_start_offset + _RECORD_PREFIX)
    chunk = Chunk.read(ReadDataStream(handle))
    data = _decompress(chunk)
    if len(data) != chunk.uncompressed_size:
        raise ChunkError(f"chunk at byte {index.chunk_start_offset}: {len(data)} bytes after "
                         f"decompression, its header says {chunk.uncompressed_size}")
    return data


def _decompress(chunk: Chunk) -> bytes:
    if chunk.compression == "":
        return bytes(chunk.data)
    if chunk.compression == "zstd":
        import zstandard

        return zstandard.decompress(chunk.data, chunk.uncompressed_size)
    if chunk.compression == "lz4":
        import lz4.frame

        return lz4.frame.decompress(chunk.data)
    raise ChunkError(f"chunk compression {chunk.compression!r} is not one of '', 'zstd', 'lz4'")


def messages_in(data: bytes, channel_ids: Optional[Set[int]], where: int) -> List[Tuple[int, int, Message]]:
    """(log time, place in the chunk, Message) of the chunk's message records, in record order;
    only those of `channel_ids` (None: all). `where` (the chunk's file offset) names it in errors."""
    found: List[Tuple[int, int, Message]] = []
    unpack_record, unpack_message = _RECORD.unpack_from, _MESSAGE.unpack_from
    end_of_data, offset, place = len(data), 0, 0
    while offset < end_of_data:
        if end_of_data - offset < _RECORD.size:
            raise ChunkError(f"chunk at byte {where}: a record is cut at byte {offset} of its records")
        opcode, length = unpack_record(data, offset)
        body = offset + _RECORD.size
        offset = body + length
        if offset > end_of_data:
            raise ChunkError(f"chunk at byte {where}: a record of {length} bytes runs past its end")
        if opcode == Opcode.MESSAGE:
            if length < _MESSAGE.size:
                raise ChunkError(f"chunk at byte {where}: a message record of {length} bytes")
            channel_id, sequence, log_time, publish_time = unpack_message(data, body)
            if channel_ids is None or channel_id in channel_ids:
                message = Message(channel_id=channel_id, log_time=log_time, data=data[body + _MESSAGE.size:offset],
                                  publish_time=publish_time, sequence=sequence)
                found.append((log_time, place, message))
        place += 1
    return found


def _chunks_for(summary: Summary, channel_ids: Optional[Set[int]]) -> List[ChunkIndex]:
    """The chunks that may hold `channel_ids` (a chunk without message indexes may hold anything)."""
    if channel_ids is None:
        return list(summary.chunk_indexes)
    return [c for c in summary.chunk_indexes
            if not c.message_index_offsets or not channel_ids.isdisjoint(c.message_index_offsets)]


def iter_messages(handle: BinaryIO, summary: Summary, topics: Optional[List[str]] = None,
                  log_time_order: bool = True) -> Iterator[Raw]:
    """(schema, channel, message) of `topics` (None: all), as `SeekingReader.iter_messages`."""
    channels: Dict[int, Channel] = summary.channels
    ids = None if topics is None else {i for i, c in channels.items() if c.topic in set(topics)}
    chunks = _chunks_for(summary, ids)

    def raw(message: Message) -> Raw:
        channel = channels[message.channel_id]
        if not channel.schema_id:
            return None, channel, message
        schema = summary.schemas.get(channel.schema_id)
        if schema is None:
            raise ValueError(f"channel {channel.topic!r} names schema {channel.schema_id}, which the file does not hold")
        return schema, channel, message

    if not log_time_order:
        for index in chunks:
            for _t, _place, message in messages_in(chunk_records(handle, index), ids, index.chunk_start_offset):
                yield raw(message)
        return
    # mcap's order: a chunk is opened once no waiting message comes before (its start, its offset)
    chunks.sort(key=lambda c: (c.message_start_time, c.chunk_start_offset))
    waiting: List[Tuple[int, int, int, Message]] = []
    next_chunk = 0
    while waiting or next_chunk < len(chunks):
        if next_chunk < len(chunks) and (not waiting or (chunks[next_chunk].message_start_time,
                                                         chunks[next_chunk].chunk_start_offset) < waiting[0][:2]):
            index = chunks[next_chunk]
            next_chunk += 1
            offset = index.chunk_start_offset
            for t, place, message in messages_in(chunk_records(handle, index), ids, offset):
                heapq.heappush(waiting, (t, offset, place, message))
            continue
        yield raw(heapq.heappop(waiting)[3])
