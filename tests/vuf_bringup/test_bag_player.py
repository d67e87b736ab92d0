"""The replay schedule (pure, no rclpy): due times from log times and rate, loops, /clock ticks,
topic selection, and the publisher QoS read from what rosbags (a second writer) records."""
from __future__ import annotations

import itertools
import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from vuf_bringup.bag.player import (
    NS_PER_S, PlayParams, bag_topics, clock_ticks, message_schedule, playback_qos, progress_line,
    select_topics, timeline,
)
from vuf_msgs_py.topics import QoSSpec

T0 = 1_700_000_000 * NS_PER_S
MESSAGES = [("/a", T0, b"a0"), ("/b", T0 + 10_000_000, b"b0"), ("/a", T0 + 30_000_000, b"a1"),
            ("/b", T0 + 30_000_000, b"b1"), ("/a", T0 + 100_000_000, b"a2")]
END = T0 + 100_000_000


def test_due_times_are_log_time_deltas_over_rate():
    for rate in (1.0, 2.0, 0.5):
        got = [(d.due_ns, d.topic, d.data) for d in message_schedule(MESSAGES, T0, rate)]
        assert got == [((t - T0) / rate, topic, data) for topic, t, data in MESSAGES]


def test_one_pass_without_loop_or_clock_is_the_messages_in_order():
    items = list(timeline(lambda: iter(MESSAGES), T0, END, PlayParams(rate=4.0)))
    assert [(d.topic, d.bag_time_ns, d.data, d.pass_index) for d in items] == [
        (topic, t, data, 0) for topic, t, data in MESSAGES]
    assert [d.due_ns for d in items] == [0, 2_500_000, 7_500_000, 7_500_000, 25_000_000]


def test_loop_replays_back_to_back_and_reopens_the_bag():
    opened = []

    def open_pass():
        opened.append(len(opened))
        return iter(MESSAGES)

    items = list(itertools.islice(timeline(open_pass, T0, END, PlayParams(rate=2.0, loop=True)),
                                  3 * len(MESSAGES)))
    span = (END - T0) / 2.0
    for k in range(3):
        one = items[k * len(MESSAGES):(k + 1) * len(MESSAGES)]
        assert [d.due_ns for d in one] == [k * span + (t - T0) / 2.0 for _, t, _ in MESSAGES]
        assert [(d.topic, d.data) for d in one] == [(topic, data) for topic, _, data in MESSAGES]
        assert {d.pass_index for d in one} == {k}
    assert opened == [0, 1, 2]  # each pass reads the bag again: nothing is held in memory


def test_clock_ticks_cover_the_bag_at_the_wall_rate():
    # 0.1 s of bag at rate 2 is 0.05 s of wall time: ticks at 0, 20, 40 ms wall and one at the end.
    ticks = list(clock_ticks(T0, END, 2.0, 50.0))
    assert [d.due_ns for d in ticks] == [0, 20_000_000, 40_000_000, 50_000_000]
    assert [d.bag_time_ns for d in ticks] == [T0, T0 + 40_000_000, T0 + 80_000_000, END]
    assert all(d.topic is None for d in ticks)


def test_tick_goes_out_before_a_message_due_at_the_same_instant():
    items = list(timeline(lambda: iter(MESSAGES), T0, END, PlayParams(clock_hz=100.0)))
    first = [(d.due_ns, d.topic) for d in items[:2]]
    assert first == [(0, None), (0, "/a")]
    at_end = [d.topic for d in items if d.due_ns == END - T0]
    assert at_end == [None, "/a"]


@settings(max_examples=60, deadline=None)
@given(deltas=st.lists(st.integers(0, 40_000_000), min_size=1, max_size=30),
       rate=st.floats(0.1, 10.0), hz=st.floats(5.0, 500.0))
def test_clock_reads_each_message_time_within_one_period(deltas, rate, hz):
    """When a message goes out, the latest tick before it carries its log time, less at most
    one wall period times the rate (plus integer-ns rounding of the due times)."""
    times = list(itertools.accumulate(deltas, initial=T0))[1:]
    start, end = times[0] - deltas[0], times[-1]
    messages = [("/x", t, b"") for t in times]
    clock = None
    for item in timeline(lambda: iter(messages), start, end, PlayParams(rate=rate, clock_hz=hz)):
        if item.topic is None:
            assert clock is None or item.bag_time_ns >= clock  # sim time never runs backwards
            clock = item.bag_time_ns
            continue
        rounding = math.ceil(rate) + 1
        assert clock is not None
        assert item.bag_time_ns - NS_PER_S / hz * rate - rounding <= clock <= item.bag_time_ns + rounding


def test_topic_selection_keeps_bag_order_and_names_missing_ones():
    available = ["/clock", "/ft_sensor/wrench", "/ee_pose"]
    assert select_topics(available, PlayParams()) == (available, [])
    chosen, missing = select_topics(available, PlayParams(topics=("/ee_pose", "/nope", "/ft_sensor/wrench")))
    assert chosen == ["/ft_sensor/wrench", "/ee_pose"] and missing == ["/nope"]
    assert select_topics(available, PlayParams(exclude_topics=("/clock",)))[0] == available[1:]


@pytest.mark.parametrize("kwargs, named", [
    ({"rate": 0.0}, "rate=0.0"), ({"rate": -1.0}, "rate=-1.0"), ({"rate": 5e3}, "rate=5000.0"),
    ({"clock_hz": -1.0}, "clock_hz=-1.0"), ({"topics": ("chatter",)}, "'chatter'"),
])
def test_bad_parameters_are_refused_naming_the_value(kwargs, named):
    with pytest.raises(ValueError, match=named.replace(".", r"\.").replace("(", r"\(")):
        PlayParams(**kwargs)


def _rosbags_qos(reliability: str, durability: str, depth: int, history: str = "KEEP_LAST"):
    from rosbags.interfaces import Qos, QosDurability, QosHistory, QosLiveliness, QosReliability, QosTime

    never = QosTime(sec=0, nsec=0)
    return Qos(history=QosHistory[history], depth=depth, reliability=QosReliability[reliability],
               durability=QosDurability[durability], deadline=never, lifespan=never,
               liveliness=QosLiveliness.AUTOMATIC, liveliness_lease_duration=never,
               avoid_ros_namespace_conventions=False)


@pytest.mark.parametrize("dump", ["v8", "v9"])
def test_qos_from_both_rosbag2_spellings(dump):
    """rosbags writes v8 profiles as rmw enum numbers and v9 ones as names; both read alike."""
    import yaml
    from rosbags.rosbag2.metadata import dump_qos_v8, dump_qos_v9

    def read(*profiles):
        dumped = dump_qos_v8(list(profiles)) if dump == "v8" else dump_qos_v9(list(profiles))
        return playback_qos(yaml.safe_load(dumped) if isinstance(dumped, str) else dumped)

    assert read(_rosbags_qos("RELIABLE", "TRANSIENT_LOCAL", 7)) == QoSSpec(7, "reliable", "transient_local")
    assert read(_rosbags_qos("BEST_EFFORT", "VOLATILE", 3)) == QoSSpec(3, "best_effort", "volatile")
    # Two publishers offering differently: promise only what both did, keep the deeper queue.
    mixed = read(_rosbags_qos("RELIABLE", "TRANSIENT_LOCAL", 5), _rosbags_qos("BEST_EFFORT", "TRANSIENT_LOCAL", 20))
    assert mixed == QoSSpec(20, "best_effort", "transient_local")
    # rosbag2 < Iron recorded history UNKNOWN with depth 0: rmw's default depth.
    assert read(_rosbags_qos("RELIABLE", "VOLATILE", 0, "UNKNOWN")) == QoSSpec(10, "reliable", "volatile")


def test_no_recorded_qos_is_the_rmw_default():
    assert playback_qos([]) == QoSSpec(depth=10, reliability="reliable", durability="volatile")


def test_progress_line():
    assert progress_line(T0 + 250_000_000, T0, T0 + NS_PER_S, 12, 40) == (
        "[RUNNING]  Bag Time 1700000000.250000  Duration 0.250000/1.000000  Published 12/40")
    assert progress_line(T0, T0, T0 + NS_PER_S, 0, 40, pass_index=2).endswith("Loop 3")


def test_bag_topics_of_a_rosbags_bag(tmp_path):
    """Types, counts, time range and QoS of a bag written by rosbags (metadata v8, MCAP)."""
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore

    store = get_typestore(Stores.ROS2_JAZZY)
    String = store.types["std_msgs/msg/String"]
    path = tmp_path / "foreign"
    with Writer(path, version=8, storage_plugin=StoragePlugin.MCAP) as writer:
        chatter = writer.add_connection("/chatter", "std_msgs/msg/String", typestore=store,
                                        offered_qos_profiles=[_rosbags_qos("RELIABLE", "TRANSIENT_LOCAL", 4)])
        fast = writer.add_connection("/fast", "std_msgs/msg/String", typestore=store,
                                     offered_qos_profiles=[_rosbags_qos("BEST_EFFORT", "VOLATILE", 30)])
        for i in range(5):
            writer.write(chatter, T0 + i * 1000, store.serialize_cdr(String(data=f"c{i}"), "std_msgs/msg/String"))
        writer.write(fast, T0 + 7000, store.serialize_cdr(String(data="f"), "std_msgs/msg/String"))
    topics, start, end = bag_topics(path)
    assert (start, end) == (T0, T0 + 7000)
    assert {n: (t.type, t.count, t.serialization_format) for n, t in topics.items()} == {
        "/chatter": ("std_msgs/msg/String", 5, "cdr"), "/fast": ("std_msgs/msg/String", 1, "cdr")}
    assert topics["/chatter"].qos == QoSSpec(4, "reliable", "transient_local")
    assert topics["/fast"].qos == QoSSpec(30, "best_effort", "volatile")


def test_player_skips_what_it_cannot_publish(ros_domain, tmp_path):
    """A bare MCAP from another writer: a type that is not installed and a non-CDR channel are
    left out with a warning naming them; a channel without QoS metadata gets rmw's default."""
    from mcap.writer import Writer

    from vuf_bringup.bag.player import BagPlayer

    path = tmp_path / "other.mcap"
    with open(path, "wb") as out:
        writer = Writer(out)
        writer.start(profile="ros2", library="test")
        string = writer.register_schema("std_msgs/msg/String", "ros2msg", b"string data")
        thing = writer.register_schema("not_installed_msgs/msg/Thing", "ros2msg", b"int32 x")
        channels = {"/s": writer.register_channel("/s", "cdr", string),
                    "/thing": writer.register_channel("/thing", "cdr", thing),
                    "/json": writer.register_channel("/json", "json", string)}
        for i, channel in enumerate(channels.values()):
            writer.add_message(channel, T0 + i, b"\x00\x01\x00\x00\x01\x00\x00\x00\x00", T0 + i)
        writer.finish()
    logs = []
    with BagPlayer(path, log=logs.append) as player:
        assert list(player.topics) == ["/s"] and player.total == 1
        assert player.topics["/s"].qos == QoSSpec(depth=10, reliability="reliable", durability="volatile")
    warnings = "\n".join(logs)
    assert "'/thing'" in warnings and "not_installed_msgs/msg/Thing" in warnings
    assert "'/json'" in warnings and "not cdr" in warnings
