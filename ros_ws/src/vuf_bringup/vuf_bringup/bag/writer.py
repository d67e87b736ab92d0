"""A rosbag2 directory writer: metadata.yaml plus one chunked, indexed MCAP file.

The MCAP file is written with the `mcap` library (profile ros2, schema encoding ros2msg from
`vuf_msgs_py.schema`, message encoding cdr, channel metadata ``offered_qos_profiles`` and
``topic_type_hash`` as rosbag2_storage_mcap writes them). Crash safety: messages collect in
the open chunk only; each finished chunk goes to the kernel in one unbuffered write, so a
process killed at any instant leaves every finished chunk readable, and metadata.yaml is
rewritten (atomically) after every chunk with the counts that are on disk. A crash therefore
loses at most the open chunk; `flush_interval_s` (of log time) bounds how old that chunk gets.
"""
from __future__ import annotations

import os
import threading
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any, BinaryIO, Dict, List, Mapping, Optional, Sequence, Union

from mcap.writer import CompressionType, IndexType, Writer

from vuf_msgs_py.schema import ros2msg_schema, split_type_name, type_hash
from vuf_msgs_py.topics import TOPICS

from .metadata import (
    QoSLike,
    TopicEntry,
    bagfile_information,
    dump_yaml,
    offered_qos_yaml,
    qos_profiles,
    write_metadata_yaml,
)

# Opcode, record length, channel id, sequence, log time, publish time.
MESSAGE_RECORD_OVERHEAD = 1 + 8 + 2 + 4 + 8 + 8
_COMPRESSION = {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4, "none": CompressionType.NONE}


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
    """What mcap's Writer writes to: every write goes straight to the kernel (no user-space
    buffer that a SIGKILL would discard); `tell` is tracked, not asked of the OS."""

    def __init__(self, path: Path, fsync: bool) -> None:
        self._file: BinaryIO = open(path, "xb", buffering=0)
        self._position = 0
        self._fsync = fsync

    def write(self, data: bytes) -> int:
        view = memoryview(data)
        while view:
            written = self._file.write(view)
            view = view[written:]
        self._position += len(data)
        return len(data)

    def tell(self) -> int:
        return self._position

    def flush(self) -> None:
        if self._fsync:
            os.fsync(self._file.fileno())

    def close(self) -> None:
        self._file.close()


@dataclass
class _Topic:
    entry: TopicEntry
    channel_id: int
    pending: int = 0  # messages in the open chunk


class BagWriter:
    """Write already-serialized CDR messages into a new rosbag2 directory at `path`.

    ``add_topic`` each topic, then ``write(topic, cdr_bytes, log_time_ns, stamp_ns)``; ``close``
    (or leave the ``with`` block) finishes the summary, the ``rosbag2`` metadata record and the
    final metadata.yaml.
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
        # The writer never closes chunks itself; `write` does, so it knows what is on disk.
        self._mcap = Writer(self._sink, chunk_size=1 << 62, compression=_COMPRESSION[options.compression],
                            index_types=IndexType.ALL)
        self._mcap.start(profile="ros2", library=f"vuf-force bag writer ({_mcap_library()})")
        self._topics: Dict[str, _Topic] = {}
        self._schemas: Dict[str, int] = {}
        self._chunk_bytes = 0
        self._chunk_start_ns: Optional[int] = None
        self._pending_range: List[Optional[int]] = [None, None]
        self._flushed_range: List[Optional[int]] = [None, None]
        self._interval_ns = int(round(options.flush_interval_s * 1e9))
        self.closed = False
        # Recorder callbacks may run on several executor threads; chunk state is shared.
        self._lock = threading.RLock()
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
        self._topics[name] = _Topic(entry, channel_id)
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
            raise KeyError(f"topic {topic!r} was not added; bag topics are {sorted(self._topics)}") from None
        if self.closed:
            self._check_open()
        log_time_ns = int(log_time_ns)
        self._mcap.add_message(channel_id=record.channel_id, log_time=log_time_ns, data=data,
                               publish_time=log_time_ns if stamp_ns is None else int(stamp_ns),
                               sequence=sequence)
        record.pending += 1
        low, high = self._pending_range
        self._pending_range = [log_time_ns if low is None or log_time_ns < low else low,
                               log_time_ns if high is None or log_time_ns > high else high]
        self._chunk_bytes += MESSAGE_RECORD_OVERHEAD + len(data)
        if self._chunk_start_ns is None:
            self._chunk_start_ns = log_time_ns
        if self._chunk_bytes >= self.options.chunk_size or (
                self._interval_ns and log_time_ns - self._chunk_start_ns >= self._interval_ns):
            self._flush()

    def flush(self) -> None:
        """Close the open chunk, hand it to the kernel and rewrite metadata.yaml."""
        with self._lock:
            self._flush()

    def _flush(self) -> None:
        self._check_open()
        if not self._chunk_bytes:
            return
        self._mcap.flush()
        for record in self._topics.values():
            record.entry.message_count += record.pending
            record.pending = 0
        self._flushed_range = _merge(self._flushed_range, self._pending_range)
        self._pending_range = [None, None]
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
        write_metadata_yaml(self.path, info)

    # -- counts -------------------------------------------------------------------------
    @property
    def counts(self) -> Dict[str, int]:
        """Messages accepted per topic (on disk or in the open chunk)."""
        return {name: t.entry.message_count + t.pending for name, t in self._topics.items()}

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

    def _info(self) -> Dict[str, Any]:
        start, end = self._flushed_range
        return bagfile_information([self.mcap_path.name], [t.entry for t in self._topics.values()],
                                   start, end, self.custom_data)

    def _write_metadata(self) -> None:
        write_metadata_yaml(self.path, self._info())

    def __enter__(self) -> "BagWriter":
        return self

    def __exit__(self, *exc_info: Any) -> None:
        self.close()


def _merge(a: List[Optional[int]], b: List[Optional[int]]) -> List[Optional[int]]:
    lows = [x for x in (a[0], b[0]) if x is not None]
    highs = [x for x in (a[1], b[1]) if x is not None]
    return [min(lows) if lows else None, max(highs) if highs else None]


def _mcap_library() -> str:
    from mcap.writer import LIBRARY_IDENTIFIER

    return LIBRARY_IDENTIFIER
