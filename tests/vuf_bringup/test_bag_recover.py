"""recover(): a cut MCAP becomes an indexed one holding exactly the messages of the chunks that
lie wholly before the cut (the truth comes from the intact file's own chunk index)."""
from __future__ import annotations

import shutil

import pytest
from mcap.data_stream import ReadDataStream
from mcap.reader import SeekingReader
from mcap.records import Chunk, Message
from mcap.stream_reader import breakup_chunk
from rclpy.serialization import serialize_message

from vuf_bringup.bag import BagWriter, WriterOptions, recover
from vuf_msgs_py import messages as m

TOPICS = {"/ft_sensor/wrench": "geometry_msgs/msg/WrenchStamped", "/ee_pose": "geometry_msgs/msg/PoseStamped",
          "/clock": "rosgraph_msgs/msg/Clock"}


@pytest.fixture(scope="module")
def intact(tmp_path_factory):
    path = tmp_path_factory.mktemp("recover") / "full"
    with BagWriter(path, WriterOptions(chunk_size=1500)) as writer:
        for name, type_name in TOPICS.items():
            writer.add_topic(name, type_name)
        writer.add_topic("/never", "std_msgs/msg/String")
        for i in range(400):
            t_ns = i * 2_000_000
            writer.write("/clock", serialize_message(m.clock(t_ns)), t_ns, t_ns)
            writer.write("/ft_sensor/wrench", serialize_message(m.wrench(t_ns, (0.01 * i, 0.0, 0.0))), t_ns + 1, t_ns)
            if i % 3 == 0:
                pose = m.pose(t_ns, (0.4, 0.001 * i, 0.3), [[1, 0, 0], [0, 1, 0], [0, 0, 1]])
                writer.write("/ee_pose", serialize_message(pose), t_ns + 2, t_ns, sequence=i)
    return path / "full_0.mcap"


def index_truth(mcap_path, cut):
    """(topic, log, publish, sequence, data) of every message in chunks ending at or before `cut`."""
    with open(mcap_path, "rb") as handle:
        summary = SeekingReader(handle).get_summary()
        kept = []
        for index in sorted(summary.chunk_indexes, key=lambda c: c.chunk_start_offset):
            if index.chunk_start_offset + index.chunk_length > cut:
                break
            handle.seek(index.chunk_start_offset + 1 + 8)
            for record in breakup_chunk(Chunk.read(ReadDataStream(handle))):
                if isinstance(record, Message):
                    kept.append((summary.channels[record.channel_id].topic, record.log_time, record.publish_time,
                                 record.sequence, record.data))
    return kept


def indexed_messages(mcap_path):
    with open(mcap_path, "rb") as handle:
        reader = SeekingReader(handle)
        summary = reader.get_summary()
        assert summary is not None and summary.chunk_indexes or summary.statistics.message_count == 0
        rows = [(c.topic, r.log_time, r.publish_time, r.sequence, r.data)
                for _, c, r in reader.iter_messages(log_time_order=False)]
    return rows, summary


def cut_copy(src, dst, fraction):
    data = src.read_bytes()
    cut = int(len(data) * fraction)
    dst.write_bytes(data[:cut])
    return cut


def test_cut_at_60_percent(intact, tmp_path):
    cut = cut_copy(intact, tmp_path / "cut.mcap", 0.6)
    expected = index_truth(intact, cut)
    report = recover(tmp_path / "cut.mcap", tmp_path / "fixed.mcap")
    got, summary = indexed_messages(tmp_path / "fixed.mcap")
    assert got == expected and len(expected) > 300
    assert report.messages == len(expected) and not report.complete and report.bytes_used <= cut
    assert {s.encoding for s in summary.schemas.values()} == {"ros2msg"}
    assert summary.statistics.message_count == len(expected)
    # Channel metadata (QoS, type hash) survives.
    assert all("offered_qos_profiles" in c.metadata for c in summary.channels.values())


@pytest.mark.parametrize("fraction", [0.02, 0.13, 0.31, 0.47, 0.74, 0.88, 0.97, 0.999])
def test_cut_anywhere(intact, tmp_path, fraction):
    cut = cut_copy(intact, tmp_path / "cut.mcap", fraction)
    report = recover(tmp_path / "cut.mcap", tmp_path / "fixed.mcap")
    got, _ = indexed_messages(tmp_path / "fixed.mcap")
    assert got == index_truth(intact, cut)
    assert report.messages == len(got)


def test_cut_exactly_at_a_chunk_end_keeps_that_chunk(intact, tmp_path):
    with open(intact, "rb") as handle:
        index = sorted(SeekingReader(handle).get_summary().chunk_indexes, key=lambda c: c.chunk_start_offset)[5]
    cut = index.chunk_start_offset + index.chunk_length
    (tmp_path / "cut.mcap").write_bytes(intact.read_bytes()[:cut])
    recover(tmp_path / "cut.mcap", tmp_path / "fixed.mcap")
    got, _ = indexed_messages(tmp_path / "fixed.mcap")
    assert got == index_truth(intact, cut) and got[-1] == index_truth(intact, cut)[-1]
    assert len(index_truth(intact, cut)) > len(index_truth(intact, cut - 1))


def test_intact_file_is_copied_whole(intact, tmp_path):
    report = recover(intact, tmp_path / "copy.mcap")
    got, summary = indexed_messages(tmp_path / "copy.mcap")
    assert report.complete and got == index_truth(intact, intact.stat().st_size)
    assert "/never" in {c.topic for c in summary.channels.values()}  # channels without messages too


def test_cut_inside_header_gives_an_empty_valid_file(intact, tmp_path):
    (tmp_path / "cut.mcap").write_bytes(intact.read_bytes()[:20])
    report = recover(tmp_path / "cut.mcap", tmp_path / "fixed.mcap")
    assert report.messages == 0 and report.stop_reason
    with open(tmp_path / "fixed.mcap", "rb") as handle:
        assert SeekingReader(handle).get_summary().statistics.message_count == 0


def test_recover_never_overwrites(intact, tmp_path):
    shutil.copy(intact, tmp_path / "x.mcap")
    with pytest.raises(FileExistsError):
        recover(intact, tmp_path / "x.mcap")


def test_chunk_cut_on_an_inner_record_boundary_is_dropped(tmp_path):
    """Another writer's file, no CRCs, no compression, cut right after a whole message inside a
    chunk: the inner records parse, but the chunk is incomplete and must not count."""
    from mcap.writer import CompressionType, Writer

    src = tmp_path / "nocrc.mcap"
    payload = bytes(range(40))
    with open(src, "wb") as out:
        writer = Writer(out, chunk_size=2000, compression=CompressionType.NONE, enable_crcs=False)
        writer.start(profile="ros2", library="test")
        schema = writer.register_schema("std_msgs/msg/String", "ros2msg", b"string data")
        channel = writer.register_channel("/x", "cdr", schema)
        for i in range(200):
            writer.add_message(channel, i, payload, i)
        writer.finish()
    with open(src, "rb") as handle:
        chunks = sorted(SeekingReader(handle).get_summary().chunk_indexes, key=lambda c: c.chunk_start_offset)
    header = 1 + 8 + 8 + 8 + 8 + 4 + 4 + 8  # opcode, length, times, size, crc, "" compression, records length
    record = 1 + 8 + 2 + 4 + 8 + 8 + len(payload)
    cut = chunks[2].chunk_start_offset + header + 5 * record  # five whole messages into chunk 2
    (tmp_path / "cut.mcap").write_bytes(src.read_bytes()[:cut])
    report = recover(tmp_path / "cut.mcap", tmp_path / "fixed.mcap")
    got, _ = indexed_messages(tmp_path / "fixed.mcap")
    assert got == index_truth(src, cut) and report.chunks == 2
    assert [r[1] for r in got] == list(range(len(got)))
