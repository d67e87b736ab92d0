"""Replaying a bag like `ros2 bag play`: a pure schedule and a thin rclpy publisher layer.

The schedule (`timeline`) turns messages in log-time order into wall-clock due times,
``due = (log_time - bag_start) / rate``, repeated pass after pass with ``loop``, with /clock ticks
at ``clock_hz`` of wall time carrying the bag time ``bag_start + due * rate``; it never reads a
clock. `BagPlayer` publishes each message's recorded CDR bytes unchanged (rclpy's
``Publisher.publish(bytes)`` is ``publish_raw``) with the QoS the bag recorded for its topic.
"""
from __future__ import annotations

import heapq
import time
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any, Callable, Dict, Iterable, Iterator, List, Mapping, NamedTuple, Optional, Sequence, Tuple, Union

from vuf_msgs_py.topics import CLOCK, CLOCK_TOPIC, QoSSpec

from .info import bag_info
from .metadata import parse_offered_qos, read_metadata_yaml
from .reader import BagReader

PathLike = Union[str, Path]
NS_PER_S = 1_000_000_000
DEFAULT_DEPTH = 10  # rmw_qos_profile_default's depth, for profiles that carry none


@dataclass(frozen=True)
class PlayParams:
    rate: float = field(default=1.0, metadata={
        "range": (1e-3, 1e3), "unit": "", "description": "playback speed: wall delay = log-time delta / rate"})
    loop: bool = field(default=False, metadata={
        "range": (False, True), "unit": "", "description": "start again from the beginning after the end"})
    clock_hz: float = field(default=0.0, metadata={
        "range": (0.0, 1e4), "unit": "Hz",
        "description": "publish /clock from the bag's log time at this wall-clock rate (0 = no clock)"})
    topics: Tuple[str, ...] = field(default=(), metadata={
        "range": None, "unit": "", "description": "topics to play (empty = every topic of the bag)"})
    exclude_topics: Tuple[str, ...] = field(default=(), metadata={
        "range": None, "unit": "", "description": "topics not to play"})

    def __post_init__(self) -> None:
        for name in ("rate", "clock_hz"):
            lo, hi = _range(name)
            value = getattr(self, name)
            if not isinstance(value, (int, float)) or not lo <= value <= hi:
                raise ValueError(f"{name}={value!r}: expected a number in [{lo}, {hi}] {_unit(name)}")
        if self.rate <= 0:
            raise ValueError(f"rate={self.rate!r}: expected a positive speed factor")
        for name in ("topics", "exclude_topics"):
            bad = [t for t in getattr(self, name) if not isinstance(t, str) or not t.startswith("/")]
            if bad:
                raise ValueError(f"{name}={bad!r}: expected absolute topic names like '/ft_sensor/wrench'")


def _range(name: str):
    return next(f for f in fields(PlayParams) if f.name == name).metadata["range"]


def _unit(name: str) -> str:
    return next(f for f in fields(PlayParams) if f.name == name).metadata["unit"]


class Due(NamedTuple):
    """One thing to publish: a message (topic set) or a clock tick (topic None)."""

    due_ns: int  # wall ns after the start of play
    bag_time_ns: int  # the message's log time, or the tick's clock value
    topic: Optional[str]
    data: bytes
    pass_index: int


# -- the schedule (pure) ------------------------------------------------------------------

def select_topics(available: Sequence[str], params: PlayParams) -> Tuple[List[str], List[str]]:
    """(topics to play in bag order, requested topics the bag does not have)."""
    wanted = set(params.topics) if params.topics else set(available)
    excluded = set(params.exclude_topics)
    chosen = [t for t in available if t in wanted and t not in excluded]
    missing = [t for t in params.topics if t not in set(available)]
    return chosen, missing


def wall_delay_ns(log_time_ns: int, start_ns: int, rate: float) -> int:
    """Wall ns after the start at which a message logged at `log_time_ns` is due."""
    return int(round((log_time_ns - start_ns) / rate))


def message_schedule(messages: Iterable[Tuple[str, int, bytes]], start_ns: int, rate: float,
                     offset_ns: int = 0, pass_index: int = 0) -> Iterator[Due]:
    """(topic, log time, data) in log-time order → Due items of one pass."""
    for topic, log_time_ns, data in messages:
        yield Due(offset_ns + wall_delay_ns(log_time_ns, start_ns, rate), int(log_time_ns), topic, data,
                  pass_index)


def clock_ticks(start_ns: int, end_ns: int, rate: float, clock_hz: float, offset_ns: int = 0,
                pass_index: int = 0) -> Iterator[Due]:
    """Ticks every 1/clock_hz s of wall time from the bag start, and one at its end, so that the
    clock reads each message's time (within one period × rate) when that message goes out."""
    span = wall_delay_ns(end_ns, start_ns, rate)
    period = NS_PER_S / clock_hz
    k = 0
    while True:
        due = int(round(k * period))
        if due >= span:
            break
        yield Due(offset_ns + due, start_ns + int(round(due * rate)), None, b"", pass_index)
        k += 1
    yield Due(offset_ns + span, end_ns, None, b"", pass_index)


def timeline(open_pass: Callable[[], Iterable[Tuple[str, int, bytes]]], start_ns: int, end_ns: int,
             params: PlayParams) -> Iterator[Due]:
    """Every Due item of the play in due order: one pass, or passes back to back with `loop`.

    A clock tick and a message due at the same instant come tick first, so that a subscriber
    on sim time already has the message's time when the message arrives.
    """
    span = wall_delay_ns(end_ns, start_ns, params.rate)
    pass_index = 0
    while True:
        offset = pass_index * span
        messages = message_schedule(open_pass(), start_ns, params.rate, offset, pass_index)
        if params.clock_hz > 0:
            ticks = clock_ticks(start_ns, end_ns, params.rate, params.clock_hz, offset, pass_index)
            yield from heapq.merge(ticks, messages, key=lambda d: d.due_ns)
        else:
            yield from messages
        if not params.loop:
            return
        pass_index += 1


def playback_qos(profiles: Sequence[Mapping[str, Any]]) -> QoSSpec:
    """The publisher QoS for a topic recorded with these offered profiles.

    No profile: rmw's default (reliable, volatile, keep_last 10). Otherwise reliable only if
    every recorded publisher offered reliable, transient_local only if every one did (so the
    player never promises more than the bag's publishers did), and the deepest recorded
    history. Both rosbag2 spellings are read: names (metadata v9) and enum numbers (v8 and older).
    """
    if not profiles:
        return QoSSpec(depth=DEFAULT_DEPTH)
    reliable = all(_policy(p.get("reliability"), _RELIABILITY, "reliable") == "reliable" for p in profiles)
    latched = all(_policy(p.get("durability"), _DURABILITY, "volatile") == "transient_local" for p in profiles)
    histories = [_policy(p.get("history"), _HISTORY, "keep_last") for p in profiles]
    depths = [int(p.get("depth") or 0) for p in profiles]
    keep_all = all(h == "keep_all" for h in histories)
    depth = max(depths) if max(depths) > 0 else DEFAULT_DEPTH
    return QoSSpec(depth=depth, reliability="reliable" if reliable else "best_effort",
                   durability="transient_local" if latched else "volatile",
                   history="keep_all" if keep_all else "keep_last")


# rmw enum numbers as rosbag2 wrote them before metadata v9; system_default, unknown and
# best_available all become the rmw default of that policy.
_RELIABILITY = {1: "reliable", 2: "best_effort", "reliable": "reliable", "best_effort": "best_effort"}
_DURABILITY = {1: "transient_local", 2: "volatile", "transient_local": "transient_local", "volatile": "volatile"}
_HISTORY = {1: "keep_last", 2: "keep_all", "keep_last": "keep_last", "keep_all": "keep_all"}


def _policy(value: Any, table: Mapping[Any, str], default: str) -> str:
    key = value.lower() if isinstance(value, str) else value
    return table.get(key, default)


def progress_line(bag_time_ns: int, start_ns: int, end_ns: int, published: int, total: int,
                  pass_index: int = 0) -> str:
    """`ros2 bag play`'s progress text: bag time, position in the bag, messages so far."""
    position = max(0, bag_time_ns - start_ns) / NS_PER_S
    loop = f" Loop {pass_index + 1}" if pass_index else ""
    return (f"[RUNNING]  Bag Time {bag_time_ns / NS_PER_S:.6f}  Duration {position:.6f}/"
            f"{(end_ns - start_ns) / NS_PER_S:.6f}  Published {published}/{total}{loop}")


# -- the bag's facts -----------------------------------------------------------------------

@dataclass(frozen=True)
class PlayTopic:
    name: str
    type: str
    serialization_format: str
    qos: QoSSpec
    count: int


def bag_topics(path: PathLike, reader: Optional[BagReader] = None) -> Tuple[Dict[str, PlayTopic], int, int]:
    """({topic: PlayTopic}, start ns, end ns) of a bag; QoS from each channel's
    ``offered_qos_profiles``, else from metadata.yaml."""
    path = Path(path)
    reader = reader or BagReader(path)
    info = bag_info(path)
    yaml_profiles = _metadata_profiles(path)
    reader.topics()  # scans files without an index, so their channels are known
    found: Dict[str, PlayTopic] = {}
    counts = {t["name"]: t["count"] for t in info["topics"]}
    for f in reader.files:
        for channel in f.channels.values():
            if channel.topic in found:
                continue
            schema = f.schemas.get(channel.schema_id)
            profiles = parse_offered_qos(channel.metadata.get("offered_qos_profiles", "")) or \
                yaml_profiles.get(channel.topic, [])
            found[channel.topic] = PlayTopic(channel.topic, schema.name if schema else "",
                                             channel.message_encoding, playback_qos(profiles),
                                             counts.get(channel.topic, 0))
    return found, int(info["start_ns"]), int(info["end_ns"])


def _metadata_profiles(path: Path) -> Dict[str, List[Dict[str, Any]]]:
    try:
        meta = read_metadata_yaml(path) if path.is_dir() else {}
    except (OSError, ValueError):
        return {}
    result = {}
    for entry in meta.get("topics_with_message_count") or []:
        topic = (entry or {}).get("topic_metadata") or {}
        profiles = topic.get("offered_qos_profiles") or []
        if isinstance(profiles, str):  # metadata v8 and older: a YAML document in a string
            profiles = parse_offered_qos(profiles)
        result[topic.get("name", "")] = [dict(p) for p in profiles if isinstance(p, Mapping)]
    return result


# -- the rclpy layer -----------------------------------------------------------------------

@dataclass
class PlayResult:
    counts: Dict[str, int]  # messages published per topic
    clock_ticks: int
    passes: int
    wall_s: float  # from the start of play to the last publish
    max_lateness_s: float  # how far behind its due time the latest publish went out
    all_acked: bool
    interrupted: bool  # ended by Ctrl-C or shutdown, not by the end of the bag


class BagPlayer:
    """Publishers for the chosen topics of a bag, and a `play` that paces them.

    `log` receives warnings and progress lines (print, by default).
    """

    def __init__(self, path: PathLike, params: PlayParams = PlayParams(), node_name: str = "vuf_bag_player",
                 log: Callable[[str], None] = print) -> None:
        import rclpy

        from vuf_msgs_py.qos import to_rclpy

        self.path = Path(path)
        self.params = params
        self.log = log
        self.reader = BagReader(self.path)
        topics, self.start_ns, self.end_ns = bag_topics(self.path, self.reader)
        chosen, missing = select_topics(list(topics), params)
        for name in missing:
            log(f"Warning: topic '{name}' is not in the bag {self.path}")
        if params.clock_hz > 0 and CLOCK_TOPIC in chosen:
            # Two /clock publishers would make sim time jump between them.
            log(f"Warning: not playing the bag's {CLOCK_TOPIC}: --clock publishes it from the log time")
            chosen.remove(CLOCK_TOPIC)
        self.context = rclpy.Context()
        rclpy.init(args=["vuf"], context=self.context)
        self.node = rclpy.create_node(node_name, context=self.context, start_parameter_services=False,
                                      enable_rosout=False, use_global_arguments=False)
        self.topics: Dict[str, PlayTopic] = {}
        self.publishers: Dict[str, Any] = {}
        for name in chosen:
            msg_class = self._message_class(topics[name])
            if msg_class is not None:
                self.topics[name] = topics[name]
                self.publishers[name] = self.node.create_publisher(msg_class, name, to_rclpy(topics[name].qos))
        self.clock_publisher = None
        if params.clock_hz > 0:
            from rosgraph_msgs.msg import Clock

            self.clock_publisher = self.node.create_publisher(Clock, CLOCK_TOPIC, to_rclpy(CLOCK))

    def _message_class(self, topic: PlayTopic) -> Optional[type]:
        """The installed class of the topic's type; None (and a warning, as rosbag2 gives)
        when the topic cannot be played."""
        from vuf_msgs_py.topics import message_class

        reason = _unplayable(topic)
        if not reason:
            try:
                return message_class(topic.type)
            except (ImportError, AttributeError, ValueError) as exc:
                reason = f"type {topic.type} is not installed ({exc})"
        self.log(f"Warning: ignoring topic '{topic.name}', reason: {reason}")
        return None

    @property
    def total(self) -> int:
        """Messages in one pass over the played topics."""
        return sum(t.count for t in self.topics.values())

    def wait_for_subscribers(self, count: int, timeout_s: float) -> List[str]:
        """Wait until every topic the player publishes (/clock too with a clock) has >= `count`
        matched subscriptions, or `timeout_s` passes; the topics still short of that. Matching
        is the rmw's own discovery. Meanwhile /clock ticks the bag's start time."""
        publishers = dict(self.publishers)
        if self.clock_publisher is not None:
            publishers[CLOCK_TOPIC] = self.clock_publisher
        deadline = time.monotonic() + timeout_s
        while self.context.ok():
            short = [n for n, p in publishers.items() if p.get_subscription_count() < count]
            if not short or time.monotonic() >= deadline:
                return short
            self._hold_clock(min(0.02, max(0.0, deadline - time.monotonic())))
        return []

    def _hold_clock(self, seconds: float) -> None:
        """`seconds` of wall time with /clock at the bag's start (at clock_hz), before play."""
        end = time.monotonic_ns() + int(seconds * NS_PER_S)
        period = int(NS_PER_S / self.params.clock_hz) if self.clock_publisher is not None else None
        while self.context.ok():
            if period is not None:
                self.clock_publisher.publish(_clock(self.start_ns))
            left = end - time.monotonic_ns()
            if left <= 0:
                return
            self._sleep_until(time.monotonic_ns() + min(left, period or left))

    def play(self, progress_interval_s: float = 1.0, ack_timeout_s: float = 5.0,
             delay_s: Optional[float] = None) -> PlayResult:
        """Publish the timeline at its due times (loops until shutdown with `loop`), after
        `delay_s` of wall time (default: none, or three clock periods with a clock, so that
        sim-time subscribers hold the bag's start time before its first message)."""
        if delay_s is None:
            delay_s = 3.0 / self.params.clock_hz if self.clock_publisher is not None else 0.0
        self._hold_clock(delay_s)
        counts = {name: 0 for name in self.topics}
        ticks, last_pass, lateness = 0, 0, 0
        shut_down = False
        # A bag without messages on the played topics has nothing to pace: play no /clock either.
        events = timeline(self._open_pass, self.start_ns, self.end_ns, self.params) if self.total else iter(())
        start = time.monotonic_ns()
        next_report = progress_interval_s * NS_PER_S if progress_interval_s > 0 else None
        try:
            for item in events:
                if not self._sleep_until(start + item.due_ns):
                    shut_down = True
                    break
                ticks += self._publish(item, counts)
                last_pass = item.pass_index
                now = time.monotonic_ns() - start
                lateness = max(lateness, now - item.due_ns)
                if next_report is not None and now >= next_report:
                    in_pass = sum(counts.values()) - self.total * item.pass_index
                    self.log(progress_line(item.bag_time_ns, self.start_ns, self.end_ns, in_pass, self.total,
                                           item.pass_index))
                    next_report = now + progress_interval_s * NS_PER_S
        except KeyboardInterrupt:  # Ctrl-C ends a (looping) play like its last message
            shut_down = True
        wall_s = (time.monotonic_ns() - start) / NS_PER_S
        # Reliable data still in flight is lost if the process ends now: wait for the acks.
        acked = False if shut_down else self.wait_for_all_acked(ack_timeout_s)
        return PlayResult(counts, ticks, last_pass + 1, wall_s, lateness / NS_PER_S, acked, shut_down)

    def _publish(self, item: Due, counts: Dict[str, int]) -> int:
        """Publish one item (the recorded bytes, or a tick); 1 for a tick, else 0."""
        if item.topic is None:
            self.clock_publisher.publish(_clock(item.bag_time_ns))
            return 1
        self.publishers[item.topic].publish(item.data)
        counts[item.topic] += 1
        return 0

    def wait_for_all_acked(self, timeout_s: float) -> bool:
        """True once every reliable publisher's data is acknowledged by all its subscribers."""
        from rclpy.duration import Duration

        deadline = time.monotonic() + timeout_s
        for publisher in self.publishers.values():
            left = max(0.0, deadline - time.monotonic())
            if not publisher.wait_for_all_acked(Duration(nanoseconds=int(left * NS_PER_S))):
                return False
        return True

    def close(self) -> None:
        self.node.destroy_node()
        self.context.try_shutdown()

    def __enter__(self) -> "BagPlayer":
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()

    def _open_pass(self) -> Iterator[Tuple[str, int, bytes]]:
        for _schema, channel, message in self.reader.raw_messages(list(self.topics)):
            yield channel.topic, message.log_time, bytes(message.data)

    def _sleep_until(self, deadline_ns: int) -> bool:
        """Sleep in short slices (so SIGINT's shutdown is seen); False once shut down."""
        while self.context.ok():
            left = deadline_ns - time.monotonic_ns()
            if left <= 0:
                return True
            time.sleep(min(left / NS_PER_S, 0.05))
        return False


def _unplayable(topic: PlayTopic) -> str:
    if not topic.type:
        return "the bag has no message type for it"
    if topic.serialization_format != "cdr":
        return f"serialization format '{topic.serialization_format}' is not cdr"
    return ""


def _clock(t_ns: int):
    from vuf_msgs_py.messages import clock

    return clock(t_ns)
