"""One chunked, indexed MCAP file assembled record by record: the bytes `mcap.writer.Writer`
writes (chunk_size never reached, every index type), at a fraction of its per-message cost.

Message and MessageIndex records, the only ones written per message, are packed here (`struct`
for one message, `add_records` for a block of records built with numpy); every other record
(Header, Schema, Channel, Chunk, ChunkIndex, Metadata, MetadataIndex, DataEnd, Statistics,
SummaryOffset, Footer) is serialised by `mcap.records` through `mcap.data_stream.RecordBuilder`,
so the format's encoding stays the library's. What is written where follows mcap 1.6's
`writer.py` and `_chunk_builder.py`: schemas and channels go into the open chunk when they are
registered, a chunk is written only once it holds a message, message indexes follow their chunk
in the order their channels first appear in it, the summary repeats schemas and channels and
has the statistics, chunk, attachment and metadata index groups and their summary offsets, and
the footer carries the summary CRC. tests/vuf_bringup/test_bag_writer.py holds the bytes to
mcap's Writer (the oracle); a change of mcap's layout shows there first.
"""
from __future__ import annotations

import struct
import zlib
from typing import Callable, Dict, List, NamedTuple, Optional, Tuple

import numpy as np
from mcap.data_stream import RecordBuilder
from mcap.opcode import Opcode
from mcap.records import (
    Channel,
    Chunk,
    ChunkIndex,
    DataEnd,
    Footer,
    Header,
    McapRecord,
    Metadata,
    MetadataIndex,
    Schema,
    Statistics,
    SummaryOffset,
)
from mcap.writer import MCAP0_MAGIC

# opcode, record length, channel id, sequence, log time, publish time; then the data
MESSAGE_HEADER = struct.Struct("<BQHIQQ")
MESSAGE_RECORD_OVERHEAD = MESSAGE_HEADER.size
MESSAGE_LENGTH_BASE = MESSAGE_RECORD_OVERHEAD - 9  # a record's length counts what follows opcode and length
OP_MESSAGE = int(Opcode.MESSAGE)
_INDEX_ENTRY = struct.Struct("<QQ")  # log time, offset of the message record in the chunk's data
_INDEX_HEADER = struct.Struct("<BQHI")  # opcode, record length, channel id, bytes of entries
_FOOTER_FIELDS = struct.Struct("<BQQQ")  # what the summary CRC covers of the footer


class ClosedChunk(NamedTuple):
    counts: Dict[int, int]  # messages per channel id
    start: int  # earliest and latest log time in the chunk
    end: int


def record_bytes(record: McapRecord) -> bytes:
    """One record as mcap serialises it."""
    builder = RecordBuilder()
    record.write(builder)
    return builder.end()


def _compressor(name: str) -> Tuple[str, Optional[Callable[[bytes], bytes]]]:
    """(the Chunk record's compression string, the function) as mcap's Writer calls them."""
    if name == "zstd":
        import zstandard

        return "zstd", zstandard.compress
    if name == "lz4":
        import lz4.frame

        return "lz4", lz4.frame.compress
    if name == "none":
        return "", None
    raise ValueError(f"compression {name!r}: expected 'zstd', 'lz4' or 'none'")


class McapFile:
    """The MCAP file handed, piece by piece, to `write` (each call one write to the kernel:
    the header, each finished chunk with its message indexes, each metadata record, the end)."""

    def __init__(self, write: Callable[[bytes], object], compression: str, profile: str, library: str) -> None:
        self._write = write
        self._compression, self._compress = _compressor(compression)
        self._position = 0
        self._schemas: List[Schema] = []
        self._channels: List[Channel] = []
        self._chunk_indexes: List[ChunkIndex] = []
        self._metadata_indexes: List[MetadataIndex] = []
        # Statistics: messages per channel in the order of each channel's first message.
        self._message_counts: Dict[int, int] = {}
        self._time_range: Optional[Tuple[int, int]] = None
        self._new_chunk()
        self._emit(MCAP0_MAGIC + record_bytes(Header(profile=profile, library=library)))

    def _new_chunk(self) -> None:
        self._chunk = bytearray()  # the chunk's uncompressed records
        self._index: Dict[int, bytearray] = {}  # channel id -> its index entries, first-seen order
        self.chunk_messages = 0
        self._chunk_start = self._chunk_end = 0

    def _emit(self, data: bytes) -> None:
        self._write(data)
        self._position += len(data)

    # -- records in the data section ------------------------------------------------------
    def register_schema(self, name: str, encoding: str, data: bytes) -> int:
        schema = Schema(id=len(self._schemas) + 1, data=data, encoding=encoding, name=name)
        self._schemas.append(schema)
        self._chunk += record_bytes(schema)
        return schema.id

    def register_channel(self, topic: str, message_encoding: str, schema_id: int, metadata: Dict[str, str]) -> int:
        channel = Channel(id=len(self._channels) + 1, topic=topic, message_encoding=message_encoding,
                          metadata=metadata, schema_id=schema_id)
        self._channels.append(channel)
        self._chunk += record_bytes(channel)
        return channel.id

    def add_message(self, channel_id: int, log_time: int, publish_time: int, sequence: int, data) -> None:
        """One Message record into the open chunk; `data` is bytes-like (len = its bytes)."""
        chunk = self._chunk
        offset = len(chunk)
        # struct raises on a time, sequence or id out of its field's range before anything changed
        chunk += MESSAGE_HEADER.pack(OP_MESSAGE, MESSAGE_LENGTH_BASE + len(data), channel_id, sequence,
                                     log_time, publish_time)
        try:
            chunk += data
        except TypeError:  # not a buffer: take the header back, the chunk stays well formed
            del chunk[offset:]
            raise
        entries = self._index.get(channel_id)
        if entries is None:
            entries = self._index[channel_id] = bytearray()
        entries += _INDEX_ENTRY.pack(log_time, offset)
        if not self.chunk_messages:
            self._chunk_start = self._chunk_end = log_time
        elif log_time < self._chunk_start:
            self._chunk_start = log_time
        elif log_time > self._chunk_end:
            self._chunk_end = log_time
        self.chunk_messages += 1

    def add_records(self, records: np.ndarray, channels: np.ndarray, log_times: np.ndarray,
                    starts: np.ndarray) -> None:
        """Message records already packed back to back (uint8), with each one's channel id, log
        time and start within `records`: appended to the open chunk and indexed, as that many
        `add_message` calls would."""
        count = len(channels)
        if not count:
            return
        base = len(self._chunk)
        self._chunk += memoryview(np.ascontiguousarray(records, np.uint8))
        order, groups = _by_channel(channels)
        entries = np.empty((count, 2), "<u8")  # (log time, offset) rows, grouped by channel
        entries[:, 0] = log_times[order]
        entries[:, 1] = starts[order] + base
        for channel, first, end in groups:
            index = self._index.get(channel)
            if index is None:
                index = self._index[channel] = bytearray()
            index += entries[first:end].tobytes()
        low, high = int(log_times.min()), int(log_times.max())
        if not self.chunk_messages:
            self._chunk_start, self._chunk_end = low, high
        else:
            self._chunk_start, self._chunk_end = min(self._chunk_start, low), max(self._chunk_end, high)
        self.chunk_messages += count

    def open_counts(self) -> Dict[int, int]:
        """Messages per channel id in the open chunk."""
        return {channel: len(entries) // _INDEX_ENTRY.size for channel, entries in self._index.items()}

    def finish_chunk(self) -> Optional[ClosedChunk]:
        """Write the open chunk and its message indexes in one write (nothing without a message)."""
        if not self.chunk_messages:
            return None
        data = self._chunk  # compressed, checksummed and copied as it is: no bytes() copy of it first
        compressed = self._compress(data) if self._compress is not None else data
        builder = RecordBuilder()
        Chunk(compression=self._compression, data=compressed, message_start_time=self._chunk_start,
              message_end_time=self._chunk_end, uncompressed_crc=zlib.crc32(data),
              uncompressed_size=len(data)).write(builder)
        chunk_length = builder.count
        offsets = self._message_indexes(builder, self._position + chunk_length)
        self._chunk_indexes.append(ChunkIndex(
            message_start_time=self._chunk_start, message_end_time=self._chunk_end,
            chunk_start_offset=self._position, chunk_length=chunk_length, message_index_offsets=offsets,
            message_index_length=builder.count - chunk_length, compression=self._compression,
            compressed_size=len(compressed), uncompressed_size=len(data)))
        self._emit(builder.end())
        closed = ClosedChunk(self.open_counts(), self._chunk_start, self._chunk_end)
        for channel, count in closed.counts.items():
            self._message_counts[channel] = self._message_counts.get(channel, 0) + count
        self._time_range = closed[1:] if self._time_range is None else (
            min(self._time_range[0], closed.start), max(self._time_range[1], closed.end))
        self._new_chunk()
        return closed

    def _message_indexes(self, builder: RecordBuilder, start: int) -> Dict[int, int]:
        """The chunk's MessageIndex records into `builder` (to be written at file offset `start`
        on); returns each one's file offset, by channel id."""
        offsets: Dict[int, int] = {}
        first = builder.count
        for channel, entries in self._index.items():
            offsets[channel] = start + builder.count - first
            builder.write(_INDEX_HEADER.pack(int(Opcode.MESSAGE_INDEX), 6 + len(entries), channel, len(entries)))
            builder.write(entries)
        return offsets

    def add_metadata(self, name: str, data: Dict[str, str]) -> None:
        record = record_bytes(Metadata(name=name, metadata=data))
        self._metadata_indexes.append(MetadataIndex(offset=self._position, length=len(record), name=name))
        self._emit(record)

    # -- the end ------------------------------------------------------------------------
    def finish(self) -> None:
        """The open chunk, DataEnd, the summary with its offsets, the footer and the closing magic."""
        self.finish_chunk()
        data_end = record_bytes(DataEnd(data_section_crc=0))  # mcap's default: no data-section CRC
        summary_start = self._position + len(data_end)
        summary, summary_offset_start = self._summary(summary_start)
        footer_start = 0 if not summary else summary_start
        crc = zlib.crc32(_FOOTER_FIELDS.pack(int(Opcode.FOOTER), 8 + 8 + 4, footer_start, summary_offset_start),
                         zlib.crc32(summary))
        footer = record_bytes(Footer(summary_start=footer_start, summary_offset_start=summary_offset_start,
                                     summary_crc=crc))
        self._emit(data_end + summary + footer + MCAP0_MAGIC)

    def _summary(self, summary_start: int) -> Tuple[bytes, int]:
        builder = RecordBuilder()
        groups = [(Opcode.SCHEMA, self._schemas), (Opcode.CHANNEL, self._channels),
                  (Opcode.STATISTICS, [self._statistics()]), (Opcode.CHUNK_INDEX, self._chunk_indexes),
                  (Opcode.ATTACHMENT_INDEX, []), (Opcode.METADATA_INDEX, self._metadata_indexes)]
        offsets = []
        for opcode, records in groups:
            group_start = builder.count
            for record in records:
                record.write(builder)
            offsets.append(SummaryOffset(group_opcode=opcode, group_start=summary_start + group_start,
                                         group_length=builder.count - group_start))
        summary_offset_start = summary_start + builder.count
        for offset in offsets:
            offset.write(builder)
        return builder.end(), summary_offset_start

    def _statistics(self) -> Statistics:
        start, end = self._time_range if self._time_range is not None else (0, 0)
        return Statistics(attachment_count=0, channel_count=len(self._channels),
                          channel_message_counts=dict(self._message_counts), chunk_count=len(self._chunk_indexes),
                          message_count=sum(self._message_counts.values()), message_end_time=end,
                          message_start_time=start, metadata_count=len(self._metadata_indexes),
                          schema_count=len(self._schemas))


def _by_channel(channels: np.ndarray) -> Tuple[np.ndarray, List[Tuple[int, int, int]]]:
    """The messages grouped by channel: a stable order (each channel's messages keep theirs) and
    (channel id, start, end) of each group in that order, listed in the order of each channel's
    first message (the order MessageIndex records and Statistics list channels in)."""
    order = np.argsort(channels, kind="stable")
    ordered = channels[order]
    bounds = [0, *(np.flatnonzero(ordered[1:] != ordered[:-1]) + 1).tolist(), len(order)]
    firsts = order[bounds[:-1]]  # each group's first message (a stable sort puts it first)
    return order, [(int(ordered[bounds[g]]), bounds[g], bounds[g + 1]) for g in np.argsort(firsts).tolist()]
