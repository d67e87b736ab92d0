"""BagWriter assembles its MCAP file itself (bag/mcap_file.py, bag/step_records.py): the file
must be byte for byte the one mcap's own `Writer` writes for the same calls.

The oracle below is the writer as it was before (vuf_bringup.bag.writer at e8542ed): an
`mcap.writer.Writer` that never closes chunks itself (chunk_size 1 << 62, every index type),
driven message by message, with the bag's chunk-closing rule copied from there: close once the
chunk's MESSAGE_RECORD_OVERHEAD + len(data) per message reach chunk_size, or the message's log
time is flush_interval_s past the chunk's first. `write_steps` is expanded for it message by
message as the writer process did (step by step, each extra just before its slot).
Hypothesis drives random sequences (topics added midway, empty messages, log times in any
order, explicit flushes, small chunks, every compression, batches of steps with extras)
through both and compares the .mcap bytes; the messages are then read back with mcap's readers
and with rosbags.
"""
from __future__ import annotations

import io
import struct
from typing import Dict, List, Optional

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from mcap.reader import SeekingReader, make_reader
from mcap.writer import LIBRARY_IDENTIFIER, CompressionType, IndexType, Writer

from vuf_bringup.bag import BagWriter, WriterOptions
from vuf_bringup.bag.metadata import TopicEntry, bagfile_information, dump_yaml, offered_qos_yaml, qos_profiles
from vuf_msgs_py.schema import ros2msg_schema, split_type_name, type_hash
from vuf_msgs_py.topics import TOPICS

OVERHEAD = 1 + 8 + 2 + 4 + 8 + 8  # the old writer's MESSAGE_RECORD_OVERHEAD
COMPRESSION = {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4, "none": CompressionType.NONE}
# Graph topics and two of other types: registering one midway puts a new schema in the open chunk.
TOPIC_POOL = [(name, spec.type) for name, spec in TOPICS.items()] + [
    ("/extra/string", "std_msgs/msg/String"), ("/extra/array", "std_msgs/msg/Float64MultiArray")]


class Oracle:
    """The pre-assembly BagWriter's MCAP path: mcap's Writer plus the old closing rule."""

    def __init__(self, name: str, options: WriterOptions) -> None:
        self.name, self.options = name, options
        self.out = io.BytesIO()
        self.mcap = Writer(self.out, chunk_size=1 << 62, compression=COMPRESSION[options.compression],
                           index_types=IndexType.ALL)
        self.mcap.start(profile="ros2", library=f"vuf-force bag writer ({LIBRARY_IDENTIFIER})")
        self.topics: Dict[str, list] = {}  # name -> [entry, channel id, pending]
        self.schemas: Dict[str, int] = {}
        self.chunk_bytes, self.chunk_start = 0, None
        self.pending_range: List[Optional[int]] = [None, None]
        self.flushed_range: List[Optional[int]] = [None, None]
        self.interval_ns = int(round(options.flush_interval_s * 1e9))

    def add_topic(self, name: str, type_name: str) -> None:
        package, namespace, short = split_type_name(type_name)
        type_name = f"{package}/{namespace}/{short}"
        qos = TOPICS[name].qos if name in TOPICS else None
        if type_name not in self.schemas:
            self.schemas[type_name] = self.mcap.register_schema(
                name=type_name, encoding="ros2msg", data=ros2msg_schema(type_name).encode("utf-8"))
        profiles = qos_profiles(qos)
        digest = type_hash(type_name)
        channel = self.mcap.register_channel(
            topic=name, message_encoding="cdr", schema_id=self.schemas[type_name],
            metadata={"offered_qos_profiles": offered_qos_yaml(profiles), "topic_type_hash": digest})
        self.topics[name] = [TopicEntry(name, type_name, "cdr", profiles, digest, 0), channel, 0]

    def write(self, topic: str, data: bytes, log_time: int, stamp: Optional[int] = None, sequence: int = 0) -> None:
        record = self.topics[topic]
        self.mcap.add_message(channel_id=record[1], log_time=log_time, data=data,
                              publish_time=log_time if stamp is None else stamp, sequence=sequence)
        record[2] += 1
        low, high = self.pending_range
        self.pending_range = [log_time if low is None or log_time < low else low,
                              log_time if high is None or log_time > high else high]
        self.chunk_bytes += OVERHEAD + len(data)
        if self.chunk_start is None:
            self.chunk_start = log_time
        if self.chunk_bytes >= self.options.chunk_size or (
                self.interval_ns and log_time - self.chunk_start >= self.interval_ns):
            self.flush()

    def write_steps(self, times, messages, extras) -> None:
        """As the writer process did (writer_process._write_steps, now removed): step i writes
        each slot's i-th message at times[i], each extra (sorted by step and slot, stably) just
        before its slot."""
        pending = sorted(extras, key=lambda e: e[:2])[::-1]
        for i, t in enumerate(times):
            for slot in range(len(messages) + 1):
                while pending and pending[-1][0] == i and pending[-1][1] == slot:
                    _, _, topic, data, log_time = pending.pop()
                    self.write(topic, data, log_time)
                if slot < len(messages):
                    topic, length, data = messages[slot]
                    self.write(topic, data[i * length:(i + 1) * length], t)

    def flush(self) -> None:
        if not self.chunk_bytes:
            return
        self.mcap.flush()
        for record in self.topics.values():
            record[0].message_count += record[2]
            record[2] = 0
        lows = [x for x in (self.flushed_range[0], self.pending_range[0]) if x is not None]
        highs = [x for x in (self.flushed_range[1], self.pending_range[1]) if x is not None]
        self.flushed_range = [min(lows) if lows else None, max(highs) if highs else None]
        self.pending_range = [None, None]
        self.chunk_bytes, self.chunk_start = 0, None

    def close(self) -> bytes:
        self.flush()
        info = bagfile_information([f"{self.name}_0.mcap"], [r[0] for r in self.topics.values()],
                                   *self.flushed_range, {})
        self.mcap.add_metadata("rosbag2", {"serialized_metadata": dump_yaml(info)})
        self.mcap.finish()
        return self.out.getvalue()

    @property
    def counts(self):
        return {name: r[0].message_count + r[2] for name, r in self.topics.items()}

    @property
    def flushed_counts(self):
        return {name: r[0].message_count for name, r in self.topics.items()}


# -- the property ---------------------------------------------------------------------------
log_times = st.one_of(st.integers(0, 50_000_000), st.integers(0, 2**62))
payload = st.binary(max_size=300)


@st.composite
def operations(draw):
    ops = []
    for _ in range(draw(st.integers(1, 40))):
        kind = draw(st.sampled_from(["write", "write", "write", "flush", "topic", "steps"]))
        if kind == "write":
            ops.append(("write", draw(st.integers(0, 99)), draw(payload), draw(log_times),
                        draw(st.one_of(st.none(), log_times)), draw(st.integers(0, 2**32 - 1))))
        elif kind == "flush":
            ops.append(("flush",))
        elif kind == "topic":
            ops.append(("topic", draw(st.integers(0, len(TOPIC_POOL) - 1))))
        else:
            n = draw(st.integers(0, 30))
            times = draw(st.lists(log_times, min_size=n, max_size=n))
            # 97 bytes: a 128-byte record, so that chunks of 1024, 2048, 4096 bytes fill exactly
            slots = draw(st.lists(st.tuples(st.integers(0, 99), st.sampled_from([0, 1, 12, 76, 97, 200])), max_size=5))
            extras = draw(st.lists(st.tuples(st.integers(0, max(n - 1, 0)), st.integers(0, len(slots)),
                                             st.integers(0, 99), payload, log_times), max_size=6 if n else 0))
            ops.append(("steps", times, slots, extras, draw(st.integers(0, 2**32 - 1))))
    return ops


def run(ops, writers, names: List[str]):
    """Apply `ops` to every writer; topic picks are modulo the topics added so far. Returns the
    messages in write order: (topic, log time, publish time, sequence, data)."""
    written = []

    def pick(i):
        return names[i % len(names)]

    for op in ops:
        if op[0] == "topic":
            name, type_name = TOPIC_POOL[op[1]]
            if name not in names:
                names.append(name)
                for w in writers:
                    w.add_topic(name, type_name)
        elif op[0] == "flush":
            for w in writers:
                w.flush()
        elif op[0] == "write":
            _, topic, data, t, stamp, sequence = op
            for w in writers:
                w.write(pick(topic), data, t, stamp, sequence)
            written.append((pick(topic), t, t if stamp is None else stamp, sequence, data))
        else:
            _, times, slot_specs, extra_specs, seed = op
            rng = np.random.default_rng(seed)
            messages = [(pick(topic), length, rng.integers(0, 256, len(times) * length, np.uint8).tobytes())
                        for topic, length in slot_specs]
            extras = [(step, slot, pick(topic), data, t) for step, slot, topic, data, t in extra_specs]
            for w in writers:
                w.write_steps(times, messages, extras)
            ordered = []
            Oracle.write_steps(_Recorder(ordered), times, messages, extras)
            written.extend((topic, t, t, 0, data) for topic, data, t in ordered)
        first, *others = writers
        for w in others:  # the same messages accepted and the same on disk, after every call
            assert (w.counts, w.flushed_counts) == (first.counts, first.flushed_counts), op[0]
    return written


class _Recorder:
    """Collects what Oracle.write_steps writes, in order."""

    def __init__(self, out):
        self.out = out

    def write(self, topic, data, log_time):
        self.out.append((topic, data, log_time))


@settings(max_examples=100, deadline=None, suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
@given(ops=operations(), chunk_size=st.one_of(st.integers(1024, 8192), st.sampled_from([1024, 2048, 4096])),
       interval=st.sampled_from([0.0, 1e-6, 1e-3, 0.02]),
       compression=st.sampled_from(sorted(COMPRESSION)))
def test_the_file_is_mcap_writers_byte_for_byte(tmp_path_factory, ops, chunk_size, interval, compression):
    options = WriterOptions(chunk_size=chunk_size, compression=compression, flush_interval_s=interval)
    path = tmp_path_factory.mktemp("w") / "bag"
    writer, oracle = BagWriter(path, options), Oracle("bag", options)
    names: List[str] = []
    for name, type_name in TOPIC_POOL[:2]:
        names.append(name)
        writer.add_topic(name, type_name)
        oracle.add_topic(name, type_name)
    written = run(ops, [writer, oracle], names)
    writer.close()
    want = oracle.close()
    got = writer.mcap_path.read_bytes()
    assert got == want, f"{len(got)} bytes, mcap's Writer {len(want)}; first difference at " \
                        f"{next((i for i, (a, b) in enumerate(zip(got, want)) if a != b), min(len(got), len(want)))}"
    with open(writer.mcap_path, "rb") as handle:
        rows = [(c.topic, m.log_time, m.publish_time, m.sequence, m.data)
                for _, c, m in make_reader(handle).iter_messages(log_time_order=False)]
    assert rows == written


# -- read back by other readers -------------------------------------------------------------
def _mixed_bag(path, options):
    """A bag of every write path: single writes, batches with extras, flushes between."""
    writer = BagWriter(path, options)
    writer.add_graph_topics()
    rng = np.random.default_rng(7)
    names = list(TOPICS)
    expected = []
    for batch in range(6):
        for _ in range(50):
            topic, t = names[int(rng.integers(len(names)))], int(rng.integers(0, 10**9))
            data = rng.integers(0, 256, int(rng.integers(0, 120)), np.uint8).tobytes()
            writer.write(topic, data, t)
            expected.append((topic, t, data))
        times = np.sort(rng.integers(0, 10**9, 200))
        messages = [(names[k], 40 + k, rng.integers(0, 256, 200 * (40 + k), np.uint8).tobytes()) for k in range(4)]
        extras = [(int(rng.integers(200)), int(rng.integers(5)), names[5], b"diag %d" % i, int(times[0])) for i in range(5)]
        writer.write_steps(times, messages, extras)
        ordered = []
        Oracle.write_steps(_Recorder(ordered), times.tolist(), messages, extras)
        expected.extend((topic, t, data) for topic, data, t in ordered)
        if batch % 2:
            writer.flush()
    writer.close()
    return writer, expected


@pytest.mark.parametrize("compression", ["zstd", "lz4", "none"])
def test_mcap_and_rosbags_read_back_every_message(tmp_path, compression):
    from rosbags.rosbag2 import Reader

    writer, expected = _mixed_bag(tmp_path / "bag", WriterOptions(chunk_size=4096, compression=compression))
    with open(writer.mcap_path, "rb") as handle:
        reader = SeekingReader(handle)
        summary = reader.get_summary()
        assert summary.statistics.message_count == len(expected)
        assert len(summary.chunk_indexes) == summary.statistics.chunk_count > 10
        rows = [(c.topic, m.log_time, m.data) for _, c, m in reader.iter_messages(log_time_order=False)]
        assert rows == expected
        by_time = [(m.log_time, c.topic) for _, c, m in reader.iter_messages(log_time_order=True)]
        assert [t for t, _ in by_time] == sorted(t for _, t, _ in expected)  # the message indexes order them
    with Reader(tmp_path / "bag") as bag:
        assert bag.message_count == len(expected)
        got = sorted((c.topic, t, bytes(raw)) for c, t, raw in bag.messages())
    assert got == sorted(expected)


def test_write_steps_makes_the_bytes_of_write(tmp_path):
    """The core backend's shape (default options, 256-step batches of ten topics): one write_steps
    per batch and `write` per message give the same file."""
    names = list(TOPICS)[:10]
    rng = np.random.default_rng(3)
    lengths = [int(x) for x in rng.integers(12, 300, len(names))]
    batched, single = BagWriter(tmp_path / "a" / "bag"), BagWriter(tmp_path / "b" / "bag")
    for w in (batched, single):
        w.add_graph_topics()
    for batch in range(12):
        times = (np.arange(256) + 256 * batch) * 2_000_000
        messages = [(n, L, rng.integers(0, 256, 256 * L, np.uint8).tobytes()) for n, L in zip(names, lengths)]
        extras = [(0, 6, "/diagnostics", b"report", int(times[0]))] if batch % 2 else []
        batched.write_steps(times, messages, extras)
        Oracle.write_steps(single, times.tolist(), messages, extras)
    batched.close()
    single.close()
    assert batched.counts == single.counts
    assert batched.mcap_path.read_bytes() == single.mcap_path.read_bytes()


@pytest.mark.parametrize("batched", [False, True], ids=["write", "write_steps"])
def test_a_chunk_that_reaches_chunk_size_exactly_closes_at_that_message(tmp_path, batched):
    """Eight 128-byte records make 1024 bytes: the chunk closes at the eighth, not the ninth."""
    options = WriterOptions(chunk_size=1024, flush_interval_s=0.0, compression="none")
    writer, oracle = BagWriter(tmp_path / "bag", options), Oracle("bag", options)
    for w in (writer, oracle):
        w.add_topic("/clock", "rosgraph_msgs/msg/Clock")
    data = bytes(range(97)) * 20
    if batched:
        writer.write_steps(list(range(20)), [("/clock", 97, data)])
    else:
        for i in range(20):
            writer.write("/clock", data[97 * i:97 * (i + 1)], i)
    for i in range(20):
        oracle.write("/clock", data[97 * i:97 * (i + 1)], i)
    assert writer.flushed_counts == oracle.flushed_counts == {"/clock": 16}
    writer.close()
    assert writer.mcap_path.read_bytes() == oracle.close()


# -- refusals -------------------------------------------------------------------------------
def test_bad_input_is_refused_and_nothing_is_written(tmp_path):
    writer, oracle = BagWriter(tmp_path / "bag"), Oracle("bag", WriterOptions())
    for w in (writer, oracle):
        w.add_topic("/clock", "rosgraph_msgs/msg/Clock")
    with pytest.raises(ValueError, match=r"/clock: 23 bytes are not 2 messages of 12"):
        writer.write_steps([0, 1], [("/clock", 12, b"\0" * 23)])
    with pytest.raises(ValueError, match="outside the 1 steps or their 1 slots"):
        writer.write_steps([0], [("/clock", 12, bytes(12))], [(1, 0, "/clock", b"", 0)])
    with pytest.raises(ValueError, match="outside the 1 steps or their 1 slots"):
        writer.write_steps([0], [("/clock", 12, bytes(12))], [(0, 2, "/clock", b"", 0)])
    with pytest.raises(KeyError, match="'/nope' was not added"):
        writer.write_steps([0], [("/nope", 12, bytes(12))])
    with pytest.raises(ValueError, match="integer nanoseconds"):
        writer.write_steps([0.5], [("/clock", 12, bytes(12))])
    with pytest.raises(ValueError, match=r"times must be in \[0,"):
        writer.write_steps([-1], [("/clock", 12, bytes(12))])
    with pytest.raises(ValueError, match="log time -5 ns"):
        writer.write_steps([0], [("/clock", 12, bytes(12))], [(0, 0, "/clock", b"", -5)])
    with pytest.raises(TypeError, match="/clock: a message must be bytes"):
        writer.write("/clock", "not bytes", 0)
    with pytest.raises(TypeError, match="/clock: messages must be a bytes-like"):
        writer.write_steps([0], [("/clock", 12, 12)])
    with pytest.raises(struct.error):
        writer.write("/clock", b"", -1)  # a log time is a uint64
    assert writer.counts == {"/clock": 0}
    writer.write("/clock", bytes(12), 5)  # still a sound bag after the refusals
    oracle.write("/clock", bytes(12), 5)
    writer.close()
    assert writer.mcap_path.read_bytes() == oracle.close()
    with pytest.raises(RuntimeError, match="closed"):
        writer.write_steps([0], [("/clock", 12, bytes(12))])
    with pytest.raises(RuntimeError, match="closed"):
        writer.write("/clock", bytes(12), 0)
