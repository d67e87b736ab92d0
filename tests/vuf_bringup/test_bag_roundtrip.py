"""BagWriter → readers: every graph topic type round-trips, checked with our reader (mcap) and
with rosbags (a second library reading the rosbag2 directory and decoding the CDR)."""
from __future__ import annotations

import array
from pathlib import Path

import numpy as np
import pytest
import yaml
from mcap.data_stream import ReadDataStream
from mcap.reader import make_reader
from mcap.records import Chunk, Message
from mcap.stream_reader import breakup_chunk
from rclpy.serialization import serialize_message

from vuf_bringup.bag import BagReader, BagWriter, WriterOptions, bag_info, format_bag_info, read_messages
from vuf_bringup.bag.series import load_series
from vuf_msgs_py import state_layout
from vuf_msgs_py.topics import TOPICS, message_class

N_PER_TOPIC = 7
DT_NS = 2_000_000
T0_NS = 1_700_000_000 * 10**9  # log times: wall-clock-like
JOINTS = [f"joint_{i}" for i in range(1, 7)]


def stamp(msg, t_ns):
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(t_ns, 10**9)
    msg.header.frame_id = "base_link"


def build(topic: str, i: int):
    """A message of `topic`'s type whose values depend on i (sim stamp = i * dt)."""
    t_ns = i * DT_NS
    msg = message_class(TOPICS[topic].type)()
    if topic == "/clock":
        msg.clock.sec, msg.clock.nanosec = divmod(t_ns, 10**9)
    elif topic in ("/joint_states", "/joint_torque_cmd"):
        stamp(msg, t_ns)
        msg.name = JOINTS
        msg.position = [0.1 * k + i for k in range(6)]
        msg.velocity = [-0.2 * k + i for k in range(6)]
        msg.effort = [1.5 * k - i for k in range(6)]
    elif topic == "/ft_sensor/wrench":
        stamp(msg, t_ns)
        msg.wrench.force.x, msg.wrench.force.y, msg.wrench.torque.z = 0.5 * i, -1.0, 0.125 * i
    elif topic == "/contact/wrench":
        stamp(msg, t_ns)
        msg.wrench.force.x, msg.wrench.force.y = 0.25 * i, -0.5
    elif topic in ("/ee_pose", "/reference/pose"):
        stamp(msg, t_ns)
        msg.pose.position.x, msg.pose.position.y, msg.pose.position.z = 0.4 + 1e-3 * i, 0.01 * i, 0.3
        msg.pose.orientation.w = 1.0
    elif topic == "/environment/surface":
        stamp(msg, t_ns)
        msg.point.x, msg.point.y = 0.4 + 1e-4 * i, 0.01 * i
    elif topic == "/impedance/offset":
        stamp(msg, t_ns)
        msg.vector.x, msg.vector.z = -1e-3 * i, 2e-3
    elif topic == "/impedance/state":
        values = {name: float(j) + 0.5 * i for j, name in enumerate(state_layout.IMPEDANCE_STATE_LABELS)}
        values["t"] = t_ns * 1e-9
        msg = state_layout.to_message(values)
    elif topic == "/robot_description":
        msg.data = f"<robot name='arm{i}'/>"
    elif topic == "/diagnostics":
        from diagnostic_msgs.msg import DiagnosticStatus, KeyValue

        stamp(msg, t_ns)
        msg.status = [DiagnosticStatus(level=b"\x01", name="arm_sim", message=f"step {i}",
                                       hardware_id="sim", values=[KeyValue(key="misses", value=str(i))])]
    else:  # a new topic in topics.py must get a builder here
        raise AssertionError(f"no test builder for {topic}")
    return msg, t_ns


def plain(value, template=None):
    """A decoded message (mcap_ros2 or rosbags) or an rclpy message as nested plain values,
    field by field as the rclpy `template` declares them (decoders add constants as fields)."""
    template = value if template is None else template
    if hasattr(template, "get_fields_and_field_types"):
        return {name: plain(getattr(value, name), getattr(template, name))
                for name in template.get_fields_and_field_types()}
    if isinstance(value, (bytes, bytearray)):  # rclpy's `byte` is b"\x01", the decoders give 1
        return value[0] if len(value) == 1 else list(value)
    if isinstance(value, (list, tuple, array.array, np.ndarray)):
        items = list(template) if isinstance(template, (list, tuple, array.array, np.ndarray)) else []
        return [plain(v, items[i] if i < len(items) else v) for i, v in enumerate(value)]
    if isinstance(value, (np.integer, np.floating)):
        return value.item()
    return value


def chunk_records(handle, index):
    handle.seek(index.chunk_start_offset + 1 + 8)  # past opcode and record length
    return breakup_chunk(Chunk.read(ReadDataStream(handle)), validate_crc=True)


@pytest.fixture(scope="module")
def written(tmp_path_factory):
    """A bag with N_PER_TOPIC messages of every graph topic, interleaved in time, small chunks."""
    path = tmp_path_factory.mktemp("bags") / "run"
    expected = []  # (topic, log_time_ns, cdr, rclpy message), in write order
    with BagWriter(path, WriterOptions(chunk_size=2048), custom_data={"scenario": "plane"}) as writer:
        writer.add_graph_topics()
        for i in range(N_PER_TOPIC):
            for k, topic in enumerate(TOPICS):
                msg, t_ns = build(topic, i)
                log_ns = T0_NS + t_ns + 1000 * k  # a receive delay, distinct per topic
                data = serialize_message(msg)
                writer.write(topic, data, log_ns, t_ns)
                expected.append((topic, log_ns, data, msg))
        counts = writer.counts
    return path, expected, counts


def test_counts_per_topic(written):
    path, _expected, counts = written
    assert counts == {topic: N_PER_TOPIC for topic in TOPICS}
    info = yaml.safe_load((path / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert {t["topic_metadata"]["name"]: t["message_count"] for t in info["topics_with_message_count"]} == counts
    assert info["message_count"] == N_PER_TOPIC * len(TOPICS)
    assert info["version"] == 9 and info["storage_identifier"] == "mcap"
    assert info["relative_file_paths"] == ["run_0.mcap"] and (path / "run_0.mcap").is_file()
    assert info["custom_data"] == {"scenario": "plane"}


def test_our_reader_round_trip(written):
    path, expected, _ = written
    got = list(read_messages(path))
    assert [(m.topic, m.log_time_ns, m.raw) for m in got] == [(t, ns, d) for t, ns, d, _ in expected]
    assert [m.type for m in got] == [TOPICS[t].type for t, *_ in expected]
    for message, (_, _, _, msg) in zip(got, expected):
        assert plain(message.decoded, msg) == plain(msg)


def test_topic_filter_and_bare_mcap(written):
    path, expected, _ = written
    assert BagReader(path).topics() == {name: spec.type for name, spec in TOPICS.items()}
    only = [(t, ns) for t, ns, *_ in expected if t in ("/ft_sensor/wrench", "/clock")]
    got = [(m.topic, m.log_time_ns) for m in read_messages(path / "run_0.mcap", ["/ft_sensor/wrench", "/clock"])]
    assert got == only


def test_rosbags_reads_the_directory(written):
    from rosbags.rosbag2 import Reader
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    path, expected, counts = written
    store = get_typestore(Stores.EMPTY)
    with Reader(path) as reader:
        for conn in reader.connections:
            store.register(get_types_from_msg(conn.msgdef.data, conn.msgtype))
        assert {c.topic: c.msgcount for c in reader.connections} == counts
        qos = {c.topic: c.ext.offered_qos_profiles[0] for c in reader.connections}
        rows = [(c.topic, ts, store.deserialize_cdr(raw, c.msgtype)) for c, ts, raw in reader.messages()]
    for topic, spec in TOPICS.items():
        assert (qos[topic].depth, qos[topic].reliability.name.lower(), qos[topic].durability.name.lower(),
                qos[topic].history.name.lower()) == (spec.qos.depth, spec.qos.reliability, spec.qos.durability,
                                                     spec.qos.history)
    assert sorted((t, ts) for t, ts, _ in rows) == sorted((t, ns) for t, ns, *_ in expected)
    by_key = {(t, ns): msg for t, ns, _, msg in expected}
    for topic, ts, decoded in rows:
        assert plain(decoded, by_key[(topic, ts)]) == plain(by_key[(topic, ts)])


def test_mcap_records_follow_rosbag2(written):
    from rosbags.typesys import Stores, get_typestore

    path, expected, _ = written
    jazzy = get_typestore(Stores.ROS2_JAZZY)
    with open(path / "run_0.mcap", "rb") as handle:
        reader = make_reader(handle)
        assert reader.get_header().profile == "ros2"
        summary = reader.get_summary()
        metadata = {m.name: m.metadata for m in reader.iter_metadata()}
    assert {s.encoding for s in summary.schemas.values()} == {"ros2msg"}
    assert len(summary.schemas) == len({t.type for t in TOPICS.values()})  # one schema per type
    for channel in summary.channels.values():
        spec = TOPICS[channel.topic]
        assert channel.message_encoding == "cdr"
        assert summary.schemas[channel.schema_id].name == spec.type
        profile = yaml.safe_load(channel.metadata["offered_qos_profiles"])[0]
        assert (profile["depth"], profile["reliability"], profile["durability"]) == (
            spec.qos.depth, spec.qos.reliability, spec.qos.durability)
        assert channel.metadata["topic_type_hash"] == jazzy.hash_rihs01(spec.type)
    assert summary.statistics.message_count == len(expected)
    assert len(summary.chunk_indexes) > 3  # 2 KiB chunks
    with open(path / "run_0.mcap", "rb") as handle:
        for index in summary.chunk_indexes:
            sizes = [31 + len(m.data) for m in chunk_records(handle, index) if isinstance(m, Message)]
            # A chunk closes with the message that takes it to the limit, and not before.
            assert sum(sizes[:-1]) < 2048
            assert index is summary.chunk_indexes[-1] or sum(sizes) >= 2048
    info = yaml.safe_load(metadata["rosbag2"]["serialized_metadata"])
    assert info["message_count"] == len(expected)


def test_publish_time_is_the_message_stamp(written):
    path, expected, _ = written
    with open(path / "run_0.mcap", "rb") as handle:
        got = [(c.topic, m.log_time, m.publish_time) for _, c, m in make_reader(handle).iter_messages()]
    assert got == [(t, ns, build(t, (ns - T0_NS) // DT_NS)[1]) for t, ns, *_ in expected]


def test_bag_info(written):
    path, expected, counts = written
    info = bag_info(path)
    assert info["message_count"] == len(expected) and info["indexed"] and not info["truncated"]
    assert {t["name"]: t["count"] for t in info["topics"]} == counts
    assert info["start_ns"] == expected[0][1] and info["end_ns"] == expected[-1][1]
    text = format_bag_info(info)
    assert "Files:             run_0.mcap\n" in text
    assert "Storage id:        mcap\n" in text
    assert f"Messages:          {len(expected)}\n" in text
    duration_ms = (expected[-1][1] - expected[0][1]) // 10**6
    assert f"Duration:          {duration_ms // 1000}.{duration_ms % 1000:03d}s\n" in text
    line = (f"Topic: /ft_sensor/wrench | Type: geometry_msgs/msg/WrenchStamped | Count: {N_PER_TOPIC} | "
            "Serialization Format: cdr")
    assert line in text
    assert text.count("Topic: ") == len(TOPICS)


def test_load_series(written):
    path, _, _ = written
    s = load_series(path)
    i = np.arange(N_PER_TOPIC)
    t = i * DT_NS * 1e-9
    np.testing.assert_array_equal(s["t"], t)
    np.testing.assert_array_equal(s["force"], 0.5 * i)
    np.testing.assert_array_equal(s["ee_x"], 0.4 + 1e-3 * i)
    np.testing.assert_array_equal(s["reference_y"], 0.01 * i)
    np.testing.assert_array_equal(s["x_e"], 0.4 + 1e-4 * i)
    np.testing.assert_array_equal(s["offset_x"], -1e-3 * i)
    np.testing.assert_array_equal(s["state_t"], t)
    for j, name in enumerate(state_layout.IMPEDANCE_STATE_LABELS):
        if name != "t":
            np.testing.assert_array_equal(s[name], j + 0.5 * i)
    assert list(s["joint_names"]) == JOINTS
    np.testing.assert_array_equal(s["joint_position"], np.add.outer(i, 0.1 * np.arange(6)))
    np.testing.assert_array_equal(s["torque_cmd"], np.subtract.outer(1.5 * np.arange(6), i).T)


def test_reads_a_bag_written_by_rosbags(tmp_path):
    """Anyone's bag: rosbags' writer (its own definitions text, its own chunking)."""
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore

    store = get_typestore(Stores.ROS2_JAZZY)
    Wrench = store.types["geometry_msgs/msg/WrenchStamped"]
    Header, Time = store.types["std_msgs/msg/Header"], store.types["builtin_interfaces/msg/Time"]
    W, V = store.types["geometry_msgs/msg/Wrench"], store.types["geometry_msgs/msg/Vector3"]
    with Writer(tmp_path / "theirs", version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        conn = writer.add_connection("/ft_sensor/wrench", Wrench.__msgtype__, typestore=store)
        for i in range(5):
            msg = Wrench(Header(Time(i, 0), "base_link"), W(V(float(i), 0.0, 0.0), V(0.0, 0.0, 0.0)))
            writer.write(conn, 100 + i, store.serialize_cdr(msg, Wrench.__msgtype__))
    s = load_series(tmp_path / "theirs")
    np.testing.assert_array_equal(s["t"], np.arange(5.0))
    np.testing.assert_array_equal(s["force"], np.arange(5.0))
    assert s["ee_t"].size == 0


def test_time_based_flush_and_counts(tmp_path):
    msg, _ = build("/ft_sensor/wrench", 1)
    data = serialize_message(msg)
    writer = BagWriter(tmp_path / "b", WriterOptions(chunk_size=1 << 20, flush_interval_s=0.01))
    writer.add_topic("/ft_sensor/wrench", "geometry_msgs/msg/WrenchStamped")
    for i in range(100):
        writer.write("/ft_sensor/wrench", data, i * DT_NS)
        # The open chunk never spans 10 ms of log time: at most 5 messages at 2 ms spacing.
        assert writer.counts["/ft_sensor/wrench"] - writer.flushed_counts["/ft_sensor/wrench"] <= 5
    on_disk = yaml.safe_load((tmp_path / "b" / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert on_disk["message_count"] == writer.flushed_counts["/ft_sensor/wrench"] >= 95
    writer.close()
    assert BagReader(tmp_path / "b").indexed


def test_writer_refuses_bad_use(tmp_path):
    (tmp_path / "full").mkdir()
    (tmp_path / "full" / "x").write_text("x")
    with pytest.raises(FileExistsError, match="not an empty directory"):
        BagWriter(tmp_path / "full")
    writer = BagWriter(tmp_path / "ok")
    writer.add_topic("/a", "std_msgs/String")
    with pytest.raises(ValueError, match="already in the bag"):
        writer.add_topic("/a", "std_msgs/msg/String")
    with pytest.raises(KeyError, match="was not added"):
        writer.write("/b", b"", 0)
    writer.close()
    with pytest.raises(RuntimeError, match="closed"):
        writer.write("/a", b"\x00\x01\x00\x00\x01\x00\x00\x00\x00", 0)
    with pytest.raises(ValueError, match="chunk_size"):
        WriterOptions(chunk_size=10)
    with pytest.raises(ValueError, match="compression"):
        WriterOptions(compression="bz2")


def test_default_qos_comes_from_topics(tmp_path):
    with BagWriter(tmp_path / "q", WriterOptions(fsync=True)) as writer:
        writer.add_topic("/robot_description", "std_msgs/msg/String")
        writer.add_topic("/elsewhere", "std_msgs/msg/String")
    info = yaml.safe_load(Path(tmp_path / "q" / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    qos = {t["topic_metadata"]["name"]: t["topic_metadata"]["offered_qos_profiles"]
           for t in info["topics_with_message_count"]}
    assert qos["/robot_description"][0]["durability"] == "transient_local"
    assert qos["/elsewhere"] == []


def _wrench_bag(path, steps):
    with BagWriter(path, WriterOptions(chunk_size=1024)) as writer:
        writer.add_topic("/ft_sensor/wrench", "geometry_msgs/msg/WrenchStamped")
        for i in steps:
            msg, t_ns = build("/ft_sensor/wrench", i)
            writer.write("/ft_sensor/wrench", serialize_message(msg), T0_NS + t_ns, t_ns)
    return path / f"{path.name}_0.mcap"


def test_series_are_sorted_by_stamp(tmp_path):
    steps = [3, 0, 4, 1, 2, 6, 5]
    s = load_series(_wrench_bag(tmp_path / "shuffled", steps).parent)
    np.testing.assert_array_equal(s["t"], np.arange(7) * DT_NS * 1e-9)
    np.testing.assert_array_equal(s["force"], 0.5 * np.arange(7))


def test_directory_of_several_files_is_merged_in_time(tmp_path):
    a = _wrench_bag(tmp_path / "a", range(0, 20, 2))
    b = _wrench_bag(tmp_path / "b", range(1, 20, 2))
    both = tmp_path / "both"
    both.mkdir()
    a.rename(both / "x_0.mcap")
    b.rename(both / "x_1.mcap")
    got = [m.decoded.wrench.force.x for m in read_messages(both)]
    assert got == [0.5 * i for i in range(20)]
    assert bag_info(both)["message_count"] == 20


def test_unreadable_inputs_are_named(tmp_path):
    (tmp_path / "junk.mcap").write_bytes(b"this is not an mcap file at all")
    with pytest.raises(ValueError, match="junk.mcap is not a readable MCAP file"):
        list(read_messages(tmp_path / "junk.mcap"))
    (tmp_path / "empty").mkdir()
    with pytest.raises(FileNotFoundError, match="holds no .mcap file"):
        BagReader(tmp_path / "empty")
    with pytest.raises(FileNotFoundError, match="no bag at"):
        BagReader(tmp_path / "missing")


def test_state_time_from_its_t_label_else_its_stamp(tmp_path):
    from std_msgs.msg import Float64MultiArray, MultiArrayDimension

    labelled = {name: 1.0 for name in state_layout.IMPEDANCE_STATE_LABELS}
    with BagWriter(tmp_path / "labelled") as writer:
        writer.add_topic("/impedance/state", "std_msgs/msg/Float64MultiArray")
        for i in range(3):
            labelled["t"] = 0.25 * i
            # Logged and stamped with wall-clock-like times: only the label says the sim time.
            writer.write("/impedance/state", serialize_message(state_layout.to_message(labelled)), T0_NS + i)
    np.testing.assert_array_equal(load_series(tmp_path / "labelled")["state_t"], [0.0, 0.25, 0.5])

    old = Float64MultiArray()
    old.layout.dim = [MultiArrayDimension(label="d,k", size=2, stride=2)]
    old.data = [40.0, 0.0]
    with BagWriter(tmp_path / "unlabelled") as writer:
        writer.add_topic("/impedance/state", "std_msgs/msg/Float64MultiArray")
        writer.write("/impedance/state", serialize_message(old), T0_NS, 3 * DT_NS)
    s = load_series(tmp_path / "unlabelled")
    np.testing.assert_array_equal(s["state_t"], [3 * DT_NS * 1e-9])
    np.testing.assert_array_equal(s["d"], [40.0])


def test_state_labels_that_change_within_a_bag_are_nan_where_absent(tmp_path):
    """A label first seen at sample 2 reads NaN before it, one gone at sample 3 NaN after."""
    from std_msgs.msg import Float64MultiArray, MultiArrayDimension

    def state(labels, values):
        msg = Float64MultiArray()
        msg.layout.dim = [MultiArrayDimension(label=",".join(labels), size=len(values), stride=len(values))]
        msg.data = list(values)
        return serialize_message(msg)

    samples = [(("t", "d"), (0.0, 1.0)), (("t", "d"), (0.1, 2.0)), (("t", "d", "k"), (0.2, 3.0, 30.0)),
               (("t", "k"), (0.3, 40.0))]
    with BagWriter(tmp_path / "changing") as writer:
        writer.add_topic("/impedance/state", "std_msgs/msg/Float64MultiArray")
        for i, (labels, values) in enumerate(samples):
            writer.write("/impedance/state", state(labels, values), T0_NS + i)
    s = load_series(tmp_path / "changing")
    np.testing.assert_array_equal(s["state_t"], [0.0, 0.1, 0.2, 0.3])
    np.testing.assert_array_equal(s["d"], [1.0, 2.0, 3.0, np.nan])
    np.testing.assert_array_equal(s["k"], [np.nan, np.nan, 30.0, 40.0])


def test_load_series_batched_is_the_message_by_message_read(written, monkeypatch):
    """rclpy's bytes of every series topic: one numpy pass per topic gives the per-message
    readers' arrays, bit for bit (and the batch path is the one taken)."""
    from vuf_bringup.bag import series as series_module

    path, _, _ = written
    batched = []
    real = series_module._batched
    monkeypatch.setattr(series_module, "_batched", lambda raws: batched.append(real(raws)) or batched[-1])
    fast = load_series(path)
    assert len(batched) == 9 and all(b is not None for b in batched)
    monkeypatch.setattr(series_module, "_batched", lambda raws: None)
    slow = load_series(path)
    assert fast.keys() == slow.keys()
    for key in fast:
        assert fast[key].dtype == slow[key].dtype and fast[key].shape == slow[key].shape, key
        assert fast[key].tobytes() == slow[key].tobytes(), key
