"""Reading rosbag2 directories and bare MCAP files (ours or anyone's with ros2msg schemas).

Indexed files are read with mcap's seeking reader; files without a summary (a writer that
died) are scanned front to back up to their last complete chunk (`stream.scan_records`).
Messages are decoded with mcap_ros2 from the schema text stored in the file, falling back to
the installed .msg definitions when a file carries none.
"""
from __future__ import annotations

import heapq
import itertools
from pathlib import Path
from typing import Any, Callable, Dict, Iterable, Iterator, List, NamedTuple, Optional, Tuple, Union

import numpy as np
from mcap.reader import SeekingReader
from mcap.records import Channel, Message, Schema
from mcap_ros2.decoder import DecoderFactory

from vuf_msgs_py import cdr, state_layout
from vuf_msgs_py.cdr import NS_PER_S
from vuf_msgs_py.schema import SchemaNotFoundError, ros2msg_schema
from vuf_msgs_py.topics import (
    CONTACT_WRENCH, EE_POSE, IMPEDANCE_STATE, JOINT_STATES, OFFSET, REFERENCE_POSE, SURFACE, TORQUE_CMD, WRENCH,
)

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
        if summary is not None and summary.chunk_indexes:
            self.indexed = True
            self.schemas = dict(summary.schemas)
            self.channels = dict(summary.channels)

    def messages(self, topics: Optional[Iterable[str]], ordered: bool = True) -> Iterator[Raw]:
        """Messages in log-time order, or in file order (cheaper) when not `ordered`."""
        wanted = None if topics is None else set(topics)
        if self.indexed:
            with self.path.open("rb") as handle:
                reader = SeekingReader(handle)
                yield from reader.iter_messages(topics=None if wanted is None else list(wanted),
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


# -- our topics as numpy series --------------------------------------------------------------

_POSITION_TOPICS = {EE_POSE: "ee", REFERENCE_POSE: "reference"}
_SERIES_TOPICS = (WRENCH, CONTACT_WRENCH, EE_POSE, SURFACE, OFFSET, IMPEDANCE_STATE, REFERENCE_POSE, JOINT_STATES, TORQUE_CMD)
RESERVED_KEYS = frozenset({
    "t", "force", "contact_t", "force_true", "ee_t", "ee_x", "ee_y", "ee_z", "surface_t", "x_e", "offset_t", "offset_x", "offset_y",
    "offset_z", "state_t", "reference_t", "reference_x", "reference_y", "reference_z", "joint_t",
    "joint_names", "joint_position", "joint_velocity", "joint_effort", "torque_t", "torque_cmd",
})


_GROUPS = {
    "t": ("force",), "contact_t": ("force_true",), "ee_t": ("ee_x", "ee_y", "ee_z"), "surface_t": ("x_e",),
    "offset_t": ("offset_x", "offset_y", "offset_z"), "state_t": (),
    "reference_t": ("reference_x", "reference_y", "reference_z"),
    "joint_t": ("joint_position", "joint_velocity", "joint_effort"), "torque_t": ("torque_cmd",),
}


def _stamp_s(decoded: Any, message: Message) -> float:
    """Header stamp in s; messages without a header use the record's publish time (its stamp)."""
    header = getattr(decoded, "header", None)
    if header is not None:
        return header.stamp.sec + header.stamp.nanosec * 1e-9
    return message.publish_time * 1e-9


def _seconds(t_ns: int) -> float:
    """A header stamp in s computed as `_stamp_s` does (sec + nanosec * 1e-9: the same float)."""
    return t_ns // NS_PER_S + (t_ns % NS_PER_S) * 1e-9


# The series' fields straight from the CDR bytes (vuf_msgs_py.cdr: any valid CDR of the type,
# either byte order, tested against rclpy and rosbags): ~1 µs a message, where mcap_ros2's
# generic decoder builds a message object in Python (~50 µs; 7-10 s for a 25 s run's bag).
def _fast_stamped(doubles: int, type_name: str):
    def read(data: bytes, _message: Message):
        t_ns, _frame, values = cdr.read_stamped(data, type_name, doubles)
        return _seconds(t_ns), values
    return read


def _fast_joint_state(data: bytes, _message: Message):
    sample = cdr.read_joint_state(data)
    return _seconds(sample.t_ns), (sample.name, sample.position, sample.velocity, sample.effort)


def _fast_state(data: bytes, message: Message):
    labels, values = cdr.read_float64_multi_array(data)
    if not labels:
        raise ValueError("Float64MultiArray has no layout dimension: not a labelled impedance state")
    return message.publish_time * 1e-9, state_layout.unpack(labels, list(values))


_FAST = {
    "geometry_msgs/msg/WrenchStamped": _fast_stamped(6, "geometry_msgs/msg/WrenchStamped"),
    "geometry_msgs/msg/PoseStamped": _fast_stamped(7, "geometry_msgs/msg/PoseStamped"),
    "geometry_msgs/msg/PointStamped": _fast_stamped(3, "geometry_msgs/msg/PointStamped"),
    "geometry_msgs/msg/Vector3Stamped": _fast_stamped(3, "geometry_msgs/msg/Vector3Stamped"),
    "sensor_msgs/msg/JointState": _fast_joint_state,
    "std_msgs/msg/Float64MultiArray": _fast_state,
}


def _slow_fields(msg: Any, message: Message):
    """(stamp s, fields) of a message object decoded by mcap_ros2, as the `_FAST` readers give them."""
    t = _stamp_s(msg, message)
    if hasattr(msg, "wrench"):
        f, q = msg.wrench.force, msg.wrench.torque
        return t, (f.x, f.y, f.z, q.x, q.y, q.z)
    if hasattr(msg, "pose"):
        p, o = msg.pose.position, msg.pose.orientation
        return t, (p.x, p.y, p.z, o.x, o.y, o.z, o.w)
    if hasattr(msg, "point") or hasattr(msg, "vector"):
        v = msg.point if hasattr(msg, "point") else msg.vector
        return t, (v.x, v.y, v.z)
    if hasattr(msg, "effort"):
        return t, (list(msg.name), list(msg.position), list(msg.velocity), list(msg.effort))
    return t, state_layout.from_message(msg)


def _matrix(rows: List[List[float]]) -> np.ndarray:
    width = max((len(r) for r in rows), default=0)
    if any(len(r) != width for r in rows):
        raise ValueError(f"joint arrays change length within the bag: {sorted({len(r) for r in rows})}")
    return np.asarray(rows, dtype=float).reshape(len(rows), width)


def _fields(decoders: "_Decoders", schema: Optional[Schema], channel: Channel, message: Message):
    """(stamp s, fields) of one series message: from the bytes when the type is one `cdr` reads,
    else (or when those bytes do not read) through mcap_ros2, whose error then names the problem."""
    fast = _FAST.get(schema.name) if schema is not None and channel.message_encoding == "cdr" else None
    if fast is not None:
        try:
            return fast(message.data, message)
        except ValueError:
            pass
    msg = decoders.decode(schema, channel, message.data)
    if msg is None:
        raise ValueError(f"cannot decode {channel.topic} ({schema.name if schema else 'no schema'})")
    return _slow_fields(msg, message)


def load_series(bag: Union[PathLike, BagReader]) -> Dict[str, np.ndarray]:
    """Numpy arrays of our topics, each topic with its own time axis (header stamp, s).

    Keys: t, force (measured: /ft_sensor/wrench force.x); contact_t, force_true (the true
    contact force: /contact/wrench force.x; empty in bags from before issue 18); ee_t, ee_x/y/z; surface_t, x_e; offset_t, offset_x/y/z;
    state_t (the state's "t" label, else its recorded stamp) and one array per other
    /impedance/state label (d, k, alpha, f_r, ...); reference_t,
    reference_x/y/z; joint_t, joint_names, joint_position/velocity/effort (N×n); torque_t,
    torque_cmd (N×n). A topic missing from the bag gives empty arrays.
    """
    reader = bag if isinstance(bag, BagReader) else BagReader(bag)
    cols: Dict[str, List[Any]] = {key: [] for key in RESERVED_KEYS if key != "joint_names"}
    state: Dict[str, List[float]] = {}
    joint_names: List[str] = []
    decoders = _Decoders()
    # File order skips the log-time merge; each topic is sorted by its stamps below.
    for schema, channel, message in reader.raw_messages(_SERIES_TOPICS, ordered=False):
        t, fields = _fields(decoders, schema, channel, message)
        topic = channel.topic
        if topic == WRENCH:
            cols["t"].append(t)
            cols["force"].append(fields[0])
        elif topic == CONTACT_WRENCH:
            cols["contact_t"].append(t)
            cols["force_true"].append(fields[0])
        elif topic in _POSITION_TOPICS:
            prefix = _POSITION_TOPICS[topic]
            cols[f"{prefix}_t"].append(t)
            for axis, value in zip("xyz", fields):
                cols[f"{prefix}_{axis}"].append(value)
        elif topic == SURFACE:
            cols["surface_t"].append(t)
            cols["x_e"].append(fields[0])
        elif topic == OFFSET:
            cols["offset_t"].append(t)
            for axis, value in zip("xyz", fields):
                cols[f"offset_{axis}"].append(value)
        elif topic == IMPEDANCE_STATE:
            values = fields
            # The array has no header: its "t" label carries the sim time it answers.
            t = values.pop("t", t)
            clash = RESERVED_KEYS.intersection(values)
            if clash:
                raise ValueError(f"/impedance/state labels {sorted(clash)} collide with series keys")
            for name in values:
                state.setdefault(name, [float("nan")] * len(cols["state_t"]))
            for name, column in state.items():
                column.append(values.get(name, float("nan")))
            cols["state_t"].append(t)
        elif topic == JOINT_STATES:
            names, position, velocity, effort = fields
            if not joint_names:
                joint_names = list(names)
            cols["joint_t"].append(t)
            cols["joint_position"].append(list(position))
            cols["joint_velocity"].append(list(velocity))
            cols["joint_effort"].append(list(effort))
        elif topic == TORQUE_CMD:
            cols["torque_t"].append(t)
            cols["torque_cmd"].append(list(fields[3]))
    series: Dict[str, np.ndarray] = {}
    for key, values in cols.items():
        if key in ("joint_position", "joint_velocity", "joint_effort", "torque_cmd"):
            series[key] = _matrix(values)
        else:
            series[key] = np.asarray(values, dtype=float)
    for name, values in state.items():
        series[name] = np.asarray(values, dtype=float)
    for time_key, members in _GROUPS.items():
        members = members + (tuple(state) if time_key == "state_t" else ())
        order = np.argsort(series[time_key], kind="stable")
        for key in (time_key,) + members:
            series[key] = series[key][order]
    series["joint_names"] = np.asarray(joint_names, dtype=str)
    return series
