"""A rosbag2 directory writer: metadata.yaml plus one chunked, indexed MCAP file.

The MCAP file is the one `mcap.writer.Writer` would write (profile ros2, schema encoding
ros2msg from `vuf_msgs_py.schema`, message encoding cdr, channel metadata
``offered_qos_profiles`` and ``topic_type_hash`` as rosbag2_storage_mcap writes them), but we
assemble it ourselves (`mcap_file.McapFile`), for speed: mcap's `Writer.add_message` is pure
Python (a Message object, a RecordBuilder per record, a MessageIndex tuple, statistics), and
`write` through it took 8-11 us a message, ~1.5 s of CPU for the core backend's ~125,000
messages of a 25 s run. Packing the Message and MessageIndex records ourselves, `write` takes
1.5-2.8 us a call (2.7-4.2 us amortised with the chunks' compression and metadata.yaml), and
`write_steps`, which lays out a batch of steps' records with numpy (`step_records`), 0.8-1.4 us
a message all included, of which ~0.2 us is the records (docs/benchmarks.md, bench_bag_writer).
Every other record is still serialised by `mcap.records`, and tests/vuf_bringup/test_bag_writer.py
holds the file byte for byte to mcap's Writer driven message by message with the same
chunk-closing rule (the oracle).

Crash safety: messages collect in the open chunk only; each finished chunk goes to the kernel
with its message indexes in one unbuffered write, so a process killed at any instant leaves
every finished chunk readable, and metadata.yaml is rewritten (atomically) after every chunk
with the counts that are on disk. A crash therefore loses at most the open chunk;
`flush_interval_s` (of log time) bounds how old that chunk gets. A chunk closes at the message
that brings its bytes (MESSAGE_RECORD_OVERHEAD + len(data) per message) to chunk_size or its
log time to flush_interval_s after the chunk's first message.
"""
from __future__ import annotations

import operator
import os
import threading
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any, BinaryIO, Dict, List, Mapping, Optional, Sequence, Tuple, Union

import numpy as np

from vuf_msgs_py.schema import ros2msg_schema, split_type_name, type_hash
from vuf_msgs_py.topics import TOPICS

from .mcap_file import MESSAGE_RECORD_OVERHEAD, McapFile
from .metadata import (
    MetadataYaml,
    QoSLike,
    TopicEntry,
    bagfile_information,
    dump_yaml,
    offered_qos_yaml,
    qos_profiles,
)
from .step_records import Extra, Records, Slot, step_records

_COMPRESSION = ("zstd", "lz4", "none")
_MAX_TIME_NS = 2**63 - 1  # write_steps' times are int64 (year 2262 in Unix time)


@dataclass(frozen=True)
class WriterOptions:
    chunk_size: int = field(default=1 << 20, metadata={
        "range": (1024, 1 << 28), "unit": "B",
        "description": "uncompressed bytes of messages per chunk; a crash loses at most one chunk"})
    compression: str = field(default="zstd", metadata={
        "range": ("zstd", "lz4", "none"), "unit": "", "description": "chunk compression"})
    flush_interval_s: float = field(default=1.0, metadata={
        "range": (0.0, 3600.0), "unit": "s",
        "description": "close the open chunk once it spans this much log time (0 = size only)"})
    fsync: bool = field(default=False, metadata={
        "range": (False, True), "unit": "",
        "description": "fsync after each chunk (survives power loss, not only a killed process)"})

    def __post_init__(self) -> None:
        lo, hi = _range("chunk_size")
        if not isinstance(self.chunk_size, int) or not lo <= self.chunk_size <= hi:
            raise ValueError(f"chunk_size={self.chunk_size!r}: expected an int in [{lo}, {hi}] bytes")
        if self.compression not in _COMPRESSION:
            raise ValueError(f"compression={self.compression!r}: expected one of {sorted(_COMPRESSION)}")
        lo, hi = _range("flush_interval_s")
        if not lo <= float(self.flush_interval_s) <= hi:
            raise ValueError(f"flush_interval_s={self.flush_interval_s!r}: expected seconds in [{lo}, {hi}]")


def _range(name: str):
    return next(f for f in fields(WriterOptions) if f.name == name).metadata["range"]


class _UnbufferedSink:
    """Where the MCAP file goes: every write straight to the kernel (no user-space buffer that
    a SIGKILL would discard)."""

    def __init__(self, path: Path, fsync: bool) -> None:
        self._file: BinaryIO = open(path, "xb", buffering=0)
        self._fsync = fsync

    def write(self, data: bytes) -> None:
        view = memoryview(data)
        while view:
            written = self._file.write(view)
            view = view[written:]

    def flush(self) -> None:
        if self._fsync:
            os.fsync(self._file.fileno())

    def close(self) -> None:
        self._file.close()


@dataclass
class _Topic:
    entry: TopicEntry  # message_count: the messages in finished chunks
    channel_id: int


class BagWriter:
    """Write already-serialized CDR messages into a new rosbag2 directory at `path`.

    ``add_topic`` each topic, then ``write(topic, cdr_bytes, log_time_ns, stamp_ns)`` (or
    ``write_steps`` for a batch of fixed-length messages); ``close`` (or leave the ``with``
    block) finishes the summary, the ``rosbag2`` metadata record and the final metadata.yaml.
    """

    def __init__(self, path: Union[str, Path], options: WriterOptions = WriterOptions(),
                 custom_data: Optional[Mapping[str, str]] = None) -> None:
        self.path = Path(path)
        if self.path.exists() and (not self.path.is_dir() or any(self.path.iterdir())):
            raise FileExistsError(f"bag path {self.path} exists and is not an empty directory; not overwriting")
        self.options = options
        self.custom_data: Dict[str, str] = {str(k): str(v) for k, v in (custom_data or {}).items()}
        self.path.mkdir(parents=True, exist_ok=True)
        self.mcap_path = self.path / f"{self.path.name}_0.mcap"
        self._sink = _UnbufferedSink(self.mcap_path, options.fsync)
        self._mcap = McapFile(self._sink.write, options.compression, profile="ros2",
                              library=f"vuf-force bag writer ({_mcap_library()})")
        self._topics: Dict[str, _Topic] = {}
        self._by_channel: Dict[int, _Topic] = {}
        self._schemas: Dict[str, int] = {}
        self._chunk_size = options.chunk_size
        self._chunk_bytes = 0  # MESSAGE_RECORD_OVERHEAD + len(data) of each message in the open chunk
        self._chunk_start_ns: Optional[int] = None  # log time of the open chunk's first message
        self._flushed_range: List[Optional[int]] = [None, None]
        self._interval_ns = int(round(options.flush_interval_s * 1e9))
        self.closed = False
        # Recorder callbacks may run on several executor threads; chunk state is shared.
        self._lock = threading.RLock()
        self._metadata = MetadataYaml(self.path)
        self._write_metadata()

    # -- topics -------------------------------------------------------------------------
    def add_topic(self, name: str, type_name: str, qos: Union[None, QoSLike, Sequence[QoSLike]] = None,
                  serialization_format: str = "cdr") -> int:
        """Register a topic (schema from the installed .msg files); returns its channel id.

        `qos` is the offered QoS (QoSSpec, rosbag2 profile dicts, or a list); default: the
        graph's QoS of that topic when it is one of ours, else none recorded.
        """
        with self._lock:
            return self._add_topic(name, type_name, qos, serialization_format)

    def _add_topic(self, name: str, type_name: str, qos: Union[None, QoSLike, Sequence[QoSLike]],
                   serialization_format: str) -> int:
        self._check_open()
        if name in self._topics:
            raise ValueError(f"topic {name!r} is already in the bag (type {self._topics[name].entry.type})")
        package, namespace, short = split_type_name(type_name)
        type_name = f"{package}/{namespace}/{short}"
        if qos is None and name in TOPICS:
            qos = TOPICS[name].qos
        if type_name not in self._schemas:
            self._schemas[type_name] = self._mcap.register_schema(
                name=type_name, encoding="ros2msg", data=ros2msg_schema(type_name).encode("utf-8"))
        profiles = qos_profiles(qos)
        digest = type_hash(type_name)
        channel_id = self._mcap.register_channel(
            topic=name, message_encoding=serialization_format, schema_id=self._schemas[type_name],
            metadata={"offered_qos_profiles": offered_qos_yaml(profiles), "topic_type_hash": digest})
        entry = TopicEntry(name, type_name, serialization_format, profiles, digest, 0)
        self._topics[name] = self._by_channel[channel_id] = _Topic(entry, channel_id)
        return channel_id

    def add_graph_topics(self, names: Optional[Sequence[str]] = None) -> None:
        """Register the graph's topics (all of `vuf_msgs_py.topics`, or `names`) with their QoS."""
        for name in names if names is not None else list(TOPICS):
            spec = TOPICS[name]
            self.add_topic(spec.name, spec.type, spec.qos)

    # -- messages -----------------------------------------------------------------------
    def write(self, topic: str, data: bytes, log_time_ns: int, stamp_ns: Optional[int] = None,
              sequence: int = 0) -> None:
        """Append one serialized message: log (receive) time, and its own stamp as publish time."""
        with self._lock:
            self._write(topic, data, log_time_ns, stamp_ns, sequence)

    def _write(self, topic: str, data: bytes, log_time_ns: int, stamp_ns: Optional[int], sequence: int) -> None:
        try:
            record = self._topics[topic]
        except KeyError:
            self._check_open()
            raise self._unknown(topic) from None
        if self.closed:
            self._check_open()
        if type(data) is not bytes:
            data = _as_bytes(topic, data)
        log_time_ns = int(log_time_ns)
        self._mcap.add_message(record.channel_id, log_time_ns, log_time_ns if stamp_ns is None else int(stamp_ns),
                               sequence, data)
        self._chunk_bytes += MESSAGE_RECORD_OVERHEAD + len(data)
        if self._chunk_start_ns is None:
            self._chunk_start_ns = log_time_ns
        if self._chunk_bytes >= self._chunk_size or (
                self._interval_ns and log_time_ns - self._chunk_start_ns >= self._interval_ns):
            self._flush()

    def write_steps(self, times: Sequence[int], messages: Sequence[Tuple[str, int, bytes]],
                    extras: Sequence[Tuple[int, int, str, bytes, int]] = ()) -> None:
        """len(times) steps at once, the bytes `write` would make of them message by message.

        `messages` are (topic, length, data): `data` holds one `length`-byte message per step,
        step i's logged (and published) at times[i]; step i writes them in the order given.
        `extras` are (step, slot, topic, data, log time): written in step `step` just before the
        message of `messages[slot]` (slot len(messages): after the step's last), in the order
        given. Everything is checked before anything is written.
        """
        with self._lock:
            self._check_open()
            self._append(step_records(*self._steps(times, messages, extras)))

    def _steps(self, times, messages, extras) -> Tuple[np.ndarray, List[Slot], List[Extra]]:
        t = _log_times(times)
        n = len(t)
        slots = []
        for topic, length, data in messages:
            channel, raw, length = self._channel(topic), _buffer(topic, data), operator.index(length)
            if length < 0 or raw.size != n * length:
                raise ValueError(f"{topic}: {raw.size} bytes are not {n} messages of {length}")
            slots.append(Slot(channel, length, raw.reshape(n, length)))
        rows = []
        for step, slot, topic, data, log_time_ns in extras:
            if not (0 <= step < n and 0 <= slot <= len(slots)):
                raise ValueError(f"an extra message ({topic} at step {step}, slot {slot}) is outside "
                                 f"the {n} steps or their {len(slots)} slots")
            log_time_ns = int(log_time_ns)
            if not 0 <= log_time_ns <= _MAX_TIME_NS:
                raise ValueError(f"{topic}: log time {log_time_ns} ns is outside [0, {_MAX_TIME_NS}]")
            rows.append(Extra(int(step), int(slot), self._channel(topic), bytes(_as_bytes(topic, data)), log_time_ns))
        rows.sort(key=lambda e: (e.step, e.slot))  # stable: the extras of one place keep their order
        return t, slots, rows

    def _append(self, records: Records) -> None:
        """Records in the open chunk, closing chunks at the messages where `_write` would."""
        ends = np.cumsum(records.sizes)
        first = 0
        while first < len(ends):
            close = self._closing(records.times, ends, first)
            stop = len(ends) if close is None else close + 1
            begin, end = (int(ends[first - 1]) if first else 0), int(ends[stop - 1])
            self._mcap.add_records(records.data[begin:end], records.channels[first:stop],
                                   records.times[first:stop], ends[first:stop] - records.sizes[first:stop] - begin)
            if self._chunk_start_ns is None:
                self._chunk_start_ns = int(records.times[first])
            self._chunk_bytes += end - begin
            if close is not None:
                self._flush()
            first = stop

    def _closing(self, times: np.ndarray, ends: np.ndarray, first: int) -> Optional[int]:
        """The first message from `first` on at which the open chunk reaches chunk_size bytes
        or spans the flush interval (`_write`'s rule), or None; `ends`: cumulative bytes."""
        before = int(ends[first - 1]) if first else 0
        # sizes are > 0, so `ends` increases strictly: the first end at or past the limit
        close = int(np.searchsorted(ends, self._chunk_size - self._chunk_bytes + before, side="left"))
        if self._interval_ns:
            start = self._chunk_start_ns if self._chunk_start_ns is not None else int(times[first])
            threshold = start + self._interval_ns  # log times are not monotonic: scan, up to the size close
            if threshold <= _MAX_TIME_NS:
                late = np.flatnonzero(times[first:close + 1] >= threshold)
                if late.size:
                    close = first + int(late[0])
        return close if close < len(ends) else None

    def flush(self) -> None:
        """Close the open chunk, hand it to the kernel and rewrite metadata.yaml."""
        with self._lock:
            self._flush()

    def _flush(self) -> None:
        self._check_open()
        if not self._chunk_bytes:
            return
        closed = self._mcap.finish_chunk()
        self._sink.flush()
        for channel, count in closed.counts.items():
            self._by_channel[channel].entry.message_count += count
        self._flushed_range = _merge(self._flushed_range, [closed.start, closed.end])
        self._chunk_bytes = 0
        self._chunk_start_ns = None
        self._write_metadata()

    def close(self) -> None:
        """Finish the file (summary, indexes, rosbag2 metadata record) and metadata.yaml."""
        with self._lock:
            self._close()

    def _close(self) -> None:
        if self.closed:
            return
        self._flush()
        info = self._info()
        self._mcap.add_metadata("rosbag2", {"serialized_metadata": dump_yaml(info)})
        self._mcap.finish()
        self._sink.flush()
        self._sink.close()
        self.closed = True
        self._metadata.write(info)

    # -- counts -------------------------------------------------------------------------
    @property
    def counts(self) -> Dict[str, int]:
        """Messages accepted per topic (on disk or in the open chunk)."""
        pending = self._mcap.open_counts()
        return {name: t.entry.message_count + pending.get(t.channel_id, 0) for name, t in self._topics.items()}

    @property
    def flushed_counts(self) -> Dict[str, int]:
        """Messages per topic in finished chunks (what survives a crash)."""
        return {name: t.entry.message_count for name, t in self._topics.items()}

    @property
    def message_count(self) -> int:
        return sum(self.counts.values())

    # -- internals ----------------------------------------------------------------------
    def _check_open(self) -> None:
        if self.closed:
            raise RuntimeError(f"bag {self.path} is closed")

    def _unknown(self, topic: str) -> KeyError:
        return KeyError(f"topic {topic!r} was not added; bag topics are {sorted(self._topics)}")

    def _channel(self, topic: str) -> int:
        try:
            return self._topics[topic].channel_id
        except KeyError:
            raise self._unknown(topic) from None

    def _info(self) -> Dict[str, Any]:
        start, end = self._flushed_range
        return bagfile_information([self.mcap_path.name], [t.entry for t in self._topics.values()],
                                   start, end, self.custom_data)

    def _write_metadata(self) -> None:
        self._metadata.write(self._info())

    def __enter__(self) -> "BagWriter":
        return self

    def __exit__(self, *exc_info: Any) -> None:
        self.close()


def _as_bytes(topic: str, data) -> Union[bytes, bytearray, memoryview]:
    """A message's bytes: bytes, bytearray, or a contiguous memoryview (as bytes)."""
    if isinstance(data, (bytes, bytearray)):
        return data
    if isinstance(data, memoryview):
        return data.cast("B")
    raise TypeError(f"{topic}: a message must be bytes, bytearray or memoryview, not {type(data).__name__}")


def _buffer(topic: str, data) -> np.ndarray:
    try:
        return np.frombuffer(data, np.uint8)
    except (TypeError, ValueError) as err:
        raise TypeError(f"{topic}: messages must be a bytes-like object ({err})") from None


def _log_times(times) -> np.ndarray:
    """`times` as int64 nanoseconds; integers in [0, 2**63) only (no float rounded silently)."""
    t = np.asarray(times)
    if t.ndim != 1 or (t.size and t.dtype.kind not in "iu"):
        raise ValueError(f"times must be a 1-D sequence of integer nanoseconds, not {t.dtype} of shape {t.shape}")
    if t.size and (t.min() < 0 or t.max() > _MAX_TIME_NS):
        raise ValueError(f"times must be in [0, {_MAX_TIME_NS}] ns, got [{t.min()}, {t.max()}]")
    return t.astype(np.int64)


def _merge(a: List[Optional[int]], b: List[Optional[int]]) -> List[Optional[int]]:
    lows = [x for x in (a[0], b[0]) if x is not None]
    highs = [x for x in (a[1], b[1]) if x is not None]
    return [min(lows) if lows else None, max(highs) if highs else None]


def _mcap_library() -> str:
    from mcap.writer import LIBRARY_IDENTIFIER

    return LIBRARY_IDENTIFIER
