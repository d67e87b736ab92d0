"""Reading rosbag2 directories and bare MCAP files (ours or anyone's with ros2msg schemas).

Indexed files are read chunk by chunk from mcap's summary (`chunk_scan`); files without a summary (a writer that
died) are scanned front to back up to their last complete chunk (`stream.scan_records`).
Messages are decoded with mcap_ros2 from the schema text stored in the file, falling back to
the installed .msg definitions when a file carries none.
"""
from __future__ import annotations

import heapq
import itertools
from pathlib import Path
from typing import Any, Callable, Dict, Iterable, Iterator, List, NamedTuple, Optional, Tuple, Union

from mcap.reader import SeekingReader
from mcap.records import Channel, Message, Schema
from mcap_ros2.decoder import DecoderFactory

from vuf_msgs_py.schema import SchemaNotFoundError, ros2msg_schema

from . import chunk_scan
from .metadata import METADATA_FILE, read_metadata_yaml
from .stream import ScanReport, scan_records

PathLike = Union[str, Path]
Raw = Tuple[Optional[Schema], Channel, Message]


class BagMessage(NamedTuple):
    topic: str
    type: str
    log_time_ns: int
    raw: bytes
    decoded: Any  # None when the type cannot be decoded (no ros2msg schema anywhere)


def bag_files(path: PathLike) -> List[Path]:
    """The MCAP files of a bag: a bare .mcap, or a directory's files (metadata.yaml order)."""
    path = Path(path)
    if path.is_file():
        return [path]
    if not path.is_dir():
        raise FileNotFoundError(f"no bag at {path}: neither an MCAP file nor a directory")
    files: List[Path] = []
    if (path / METADATA_FILE).is_file():
        info = read_metadata_yaml(path)
        files = [path / Path(name).name for name in info.get("relative_file_paths", [])]
        files = [f for f in files if f.is_file()]
    if not files:
        files = sorted(path.glob("*.mcap"))
    if not files:
        raise FileNotFoundError(f"bag directory {path} holds no .mcap file")
    return files


class _File:
    """One MCAP file: indexed when it has a summary with chunk indexes, scanned otherwise."""

    def __init__(self, path: Path) -> None:
        self.path = path
        self.indexed = False
        self.scan: Optional[ScanReport] = None
        self.schemas: Dict[int, Schema] = {}
        self.channels: Dict[int, Channel] = {}
        with path.open("rb") as handle:
            try:
                summary = SeekingReader(handle).get_summary()
            except Exception:  # noqa: BLE001 - no readable footer/summary: scan instead
                summary = None
        self._summary = summary
        if summary is not None and summary.chunk_indexes:
            self.indexed = True
            self.schemas = dict(summary.schemas)
            self.channels = dict(summary.channels)

    def messages(self, topics: Optional[Iterable[str]], ordered: bool = True) -> Iterator[Raw]:
        """Messages in log-time order, or in file order (cheaper) when not `ordered`."""
        wanted = None if topics is None else set(topics)
        if self.indexed:
            with self.path.open("rb") as handle:
                yield from chunk_scan.iter_messages(handle, self._summary, None if wanted is None else list(wanted),
                                                    log_time_order=ordered)
            return
        yield from self._scanned(wanted, ordered)

    def _scanned(self, wanted: Optional[set], ordered: bool) -> Iterator[Raw]:
        report = ScanReport(str(self.path))
        found: List[Raw] = []
        for record in scan_records(self.path, report):
            if isinstance(record, Schema):
                self.schemas[record.id] = record
            elif isinstance(record, Channel):
                self.channels[record.id] = record
            elif isinstance(record, Message):
                channel = self.channels.get(record.channel_id)
                if channel is None or (wanted is not None and channel.topic not in wanted):
                    continue
                found.append((self.schemas.get(channel.schema_id), channel, record))
        self.scan = report
        if report.bytes_used == 0 and report.stop_reason:
            raise ValueError(f"{self.path} is not a readable MCAP file: {report.stop_reason}")
        if ordered:
            found.sort(key=lambda item: item[2].log_time)  # stable: file order within one time
        yield from found


class BagReader:
    """A bag to iterate: `messages(topics)` yields BagMessage in log-time order."""

    def __init__(self, path: PathLike) -> None:
        self.path = Path(path)
        self.files = [_File(p) for p in bag_files(self.path)]

    @property
    def indexed(self) -> bool:
        return all(f.indexed for f in self.files)

    def topics(self) -> Dict[str, str]:
        """Topic → type, from the summaries (indexed files) or a scan."""
        result: Dict[str, str] = {}
        for f in self.files:
            if not f.indexed and f.scan is None:
                for _ in f.messages(topics=[]):
                    pass
            for channel in f.channels.values():
                schema = f.schemas.get(channel.schema_id)
                result[channel.topic] = schema.name if schema else ""
        return result

    def raw_messages(self, topics: Optional[Iterable[str]] = None, ordered: bool = True) -> Iterator[Raw]:
        """(schema, channel, message) records of all files, merged in log-time order (or, when
        not `ordered`, file after file in file order)."""
        topics = None if topics is None else list(topics)
        streams = [f.messages(topics, ordered) for f in self.files]
        if not ordered:
            return itertools.chain.from_iterable(streams)
        if len(streams) == 1:
            return streams[0]
        return heapq.merge(*streams, key=lambda item: item[2].log_time)

    def messages(self, topics: Optional[Iterable[str]] = None, decode: bool = True) -> Iterator[BagMessage]:
        decoders = _Decoders()
        for schema, channel, message in self.raw_messages(topics):
            type_name = schema.name if schema else ""
            decoded = decoders.decode(schema, channel, message.data) if decode else None
            yield BagMessage(channel.topic, type_name, message.log_time, message.data, decoded)


def read_messages(path: PathLike, topics: Optional[Iterable[str]] = None,
                  decode: bool = True) -> Iterator[BagMessage]:
    """Iterate the messages of the bag at `path` (directory or .mcap), optionally only `topics`."""
    return BagReader(path).messages(topics, decode)


class _Decoders:
    """mcap_ros2 decoders keyed by schema content (ids repeat across files)."""

    def __init__(self) -> None:
        self._factory = DecoderFactory()
        self._by_key: Dict[Tuple[str, bytes, str], Optional[Callable[[bytes], Any]]] = {}
        self._next_id = 1

    def decode(self, schema: Optional[Schema], channel: Channel, data: bytes) -> Any:
        decoder = self._decoder(schema, channel)
        return None if decoder is None else decoder(data)

    def _decoder(self, schema: Optional[Schema], channel: Channel) -> Optional[Callable[[bytes], Any]]:
        name = schema.name if schema else ""
        key = (name, schema.data if schema else b"", schema.encoding if schema else "")
        if key in self._by_key:
            return self._by_key[key]
        text = schema.data if schema is not None and schema.encoding == "ros2msg" and schema.data else None
        if text is None:
            text = _installed_schema(name)
        decoder = None
        if text is not None:
            # A private id per distinct schema: the factory caches by id, and ids repeat across files.
            self._next_id += 1
            private = Schema(id=self._next_id, name=name, encoding="ros2msg", data=text)
            try:
                decoder = self._factory.decoder_for(channel.message_encoding, private)
            except Exception:  # noqa: BLE001 - an unparsable definition leaves the type undecoded
                decoder = None
        self._by_key[key] = decoder
        return decoder


def _installed_schema(name: str) -> Optional[bytes]:
    if not name:
        return None
    try:
        return ros2msg_schema(name).encode("utf-8")
    except (SchemaNotFoundError, ValueError):
        return None
