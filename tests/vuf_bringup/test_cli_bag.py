"""`vuf bag info|play|plot|metrics|recover` on real bags and real processes.

play: a bag of graph topics played by the `vuf` process and re-recorded by the real
mcap_recorder node holds the same payload bytes in the same order per topic; a bag written by
rosbags (another library, metadata v8) plays to plain subscribers with its recorded QoS.
"""
from __future__ import annotations

import argparse
import json
import math
import re
import sys
import time
from pathlib import Path

import pytest
from matplotlib.image import imread
from mcap.data_stream import ReadDataStream
from mcap.reader import SeekingReader
from mcap.records import Chunk, Message
from mcap.stream_reader import breakup_chunk
from rclpy.serialization import deserialize_message, serialize_message

from vuf_bringup.bag import BagReader, BagWriter, WriterOptions
from vuf_bringup.commands import bag as bag_command
from vuf_bringup.commands.bag import run_names
from vuf_bringup.process import NodeProcess, isolated_env
from vuf_msgs_py import messages as m
from vuf_msgs_py import state_layout
from vuf_msgs_py.topics import TOPICS

VUF = Path(sys.executable).with_name("vuf")
T0 = 1_700_000_000 * 10**9
STEP_NS = 10_000_000  # 100 Hz per topic
STEPS = 100  # 1 s of bag
EYE = [[1, 0, 0], [0, 1, 0], [0, 0, 1]]
JOINTS = [f"joint_{i}" for i in range(1, 7)]
PLAYED = ("/ft_sensor/wrench", "/ee_pose", "/joint_states", "/impedance/state", "/diagnostics",
          "/robot_description")


def graph_messages(i: int):
    """(topic, message) of step i: values that differ from step to step."""
    t = i * STEP_NS
    yield "/ft_sensor/wrench", m.wrench(t, (0.05 * i, -0.5, 1e-3 * i))
    yield "/ee_pose", m.pose(t, (0.4 + 1e-4 * i, 0.01 * i, 0.3), EYE)
    yield "/joint_states", m.joint_state(t, JOINTS, [0.1 * k + i for k in range(6)], [0.0] * 6, [i] * 6)
    values = {name: float(j) + 0.25 * i for j, name in enumerate(state_layout.IMPEDANCE_STATE_LABELS)}
    values["t"] = t * 1e-9
    yield "/impedance/state", state_layout.to_message(values)
    if i % 20 == 0:
        yield "/diagnostics", m.diagnostic_array(t, [("arm_sim", 0, f"step {i}", {"i": i})])


def on_the_wire(cdr: bytes) -> bytes:
    """A payload as a subscriber in another process receives it: Fast DDS pads every serialized
    payload with zeros to a multiple of 4 bytes (a bag recorded from a live graph holds these)."""
    return cdr + b"\0" * (-len(cdr) % 4)


def write_graph_bag(path: Path, with_clock: bool = False) -> dict:
    """A bag of graph topics as a recorder writes them (payloads as received, `on_the_wire`);
    returns {topic: [cdr, ...]} in write (= log-time) order."""
    from std_msgs.msg import String

    written = {}
    with BagWriter(path, WriterOptions(chunk_size=4096)) as writer:
        writer.add_graph_topics(list(PLAYED) + (["/clock"] if with_clock else []))

        def put(topic, msg, t):
            data = on_the_wire(serialize_message(msg))
            writer.write(topic, data, T0 + t)
            written.setdefault(topic, []).append(data)

        put("/robot_description", String(data="<robot name='arm'/>"), 0)
        for i in range(STEPS + 1):
            if with_clock:  # 1234 ns off the step: tells the bag's clock from the player's ticks
                put("/clock", m.clock(T0 + i * STEP_NS + 1234), i * STEP_NS)
            for topic, msg in graph_messages(i):
                put(topic, msg, i * STEP_NS)
    return written


def start_vuf(launch, tmp_path: Path, *args: str) -> NodeProcess:
    """`vuf ARGS` in the test's domain, stdout to a file, stopped and reaped by the fixture."""
    out = tmp_path / f"vuf-{len(launch.processes)}.out"
    proc = NodeProcess("vuf", [str(VUF), *args], isolated_env(launch.domain_id), stdout_path=str(out))
    proc.stdout_file = out
    launch.processes.append(proc)
    return proc


def finish(proc: NodeProcess, timeout: float = 60.0) -> str:
    code = proc.popen.wait(timeout=timeout)
    text = proc.stdout_file.read_text()
    assert code == 0, f"vuf exited {code}:\n{text}\n{proc.stderr_tail()}"
    return text


def recorder_counts(ros_probe, timeout: float = 10.0) -> dict:
    from std_srvs.srv import Trigger

    _context, node, executor = ros_probe
    client = node.create_client(Trigger, "/mcap_recorder/stats")
    try:
        deadline = time.monotonic() + timeout
        while not client.service_is_ready():
            assert time.monotonic() < deadline, "recorder's ~/stats service never appeared"
            executor.spin_once(timeout_sec=0.05)
        future = client.call_async(Trigger.Request())
        while not future.done():
            assert time.monotonic() < deadline, "recorder's ~/stats did not answer"
            executor.spin_once(timeout_sec=0.05)
        return json.loads(future.result().message)["counts"]
    finally:
        node.destroy_client(client)


def wait_for_recorded(ros_probe, expected: dict, timeout: float = 20.0) -> dict:
    """Recorder counts once they hold `expected` ({topic: n}), or the last seen on timeout."""
    deadline = time.monotonic() + timeout
    while True:
        counts = recorder_counts(ros_probe)
        if all(counts.get(t, 0) >= n for t, n in expected.items()) or time.monotonic() > deadline:
            return counts
        _context, _node, executor = ros_probe
        executor.spin_once(timeout_sec=0.1)


def recorded(bag: Path) -> dict:
    """{topic: [(log time, data), ...]} in file (= arrival) order."""
    got = {}
    for _schema, channel, message in BagReader(bag).raw_messages(ordered=False):
        got.setdefault(channel.topic, []).append((message.log_time, bytes(message.data)))
    return got


def play_and_record(launch, ros_probe, tmp_path, source: dict, bag: Path, *play_args: str):
    out = tmp_path / "rerecorded"
    recorder = launch.start("mcap_recorder", "-p", f"output:={out}")
    text = finish(start_vuf(launch, tmp_path, "bag", "play", str(bag), *play_args))
    expected = {t: len(v) for t, v in source.items() if t != "/clock"}
    counts = wait_for_recorded(ros_probe, expected)
    assert {t: counts.get(t, 0) for t in expected} == expected, text
    result = recorder.stop()
    assert result.returncode == 0 and result.signal_used == "SIGINT", recorder.stderr_tail()
    return recorded(out), text


def wall_seconds(text: str) -> float:
    return float(re.search(r"pass\(es\) in ([0-9.]+) s", text).group(1))


@pytest.mark.parametrize("rate", [1.0, 2.0])
def test_play_then_rerecord_gives_the_same_bytes_in_order(launch, ros_probe, tmp_path, rate):
    bag = tmp_path / "source"
    source = write_graph_bag(bag)
    got, text = play_and_record(launch, ros_probe, tmp_path, source, bag, "--rate", str(rate),
                                "--progress-interval", "0.2")
    assert {t: [data for _, data in rows] for t, rows in got.items() if rows} == source
    assert f"Done: {sum(map(len, source.values()))} messages" in text
    # Paced, not burst: the last message is due (bag span) / rate after the first.
    span = STEPS * STEP_NS * 1e-9
    assert span / rate <= wall_seconds(text) < span / rate + 0.5
    assert "[RUNNING]" in text  # progress lines, every 0.2 s


def test_play_with_clock_drives_the_recorder_sim_time(launch, ros_probe, tmp_path):
    bag = tmp_path / "source"
    source = write_graph_bag(bag, with_clock=True)
    hz = 100.0
    got, text = play_and_record(launch, ros_probe, tmp_path, source, bag, "--clock", str(hz))
    assert "not playing the bag's /clock" in text
    for topic in PLAYED:
        assert [data for _, data in got[topic]] == source[topic]
    # The recorder logs each stamped message at its own header stamp (issue 16: as the core
    # backend does), not at the sim time it arrived: the stamps of this bag (0..1 s) differ from
    # its log times (T0 + 0..1 s) and from the player's clock (T0 + ...), so this tells them apart.
    for topic in ("/ft_sensor/wrench", "/ee_pose", "/joint_states"):
        times = [t for t, _ in got[topic]]
        assert times == [i * STEP_NS for i in range(STEPS + 1)], topic
    states = [t for t, _ in got["/impedance/state"]]
    assert states == [i * STEP_NS for i in range(STEPS + 1)], "the labelled state's t"
    # The recorded /clock is the player's (tick values), never the bag's own (offset by 1234 ns).
    clocks = [deserialize_message(d, _clock_type()).clock for _, d in got["/clock"]]
    values = [c.sec * 10**9 + c.nanosec for c in clocks]
    assert values and values == sorted(values)
    assert all(T0 <= v <= T0 + STEPS * STEP_NS and (v - T0) % 1_000_000 == 0 for v in values)


def test_loop_replays_the_chosen_topic_until_interrupted(launch, ros_probe, tmp_path):
    from geometry_msgs.msg import WrenchStamped
    from rclpy.qos import QoSProfile, ReliabilityPolicy

    bag = tmp_path / "source"
    source = write_graph_bag(bag)["/ft_sensor/wrench"]
    _context, node, executor = ros_probe
    received = []
    node.create_subscription(WrenchStamped, "/ft_sensor/wrench", received.append,
                             QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE), raw=True)
    proc = start_vuf(launch, tmp_path, "bag", "play", str(bag), "--loop", "--rate", "4",
                     "--topics", "/ft_sensor/wrench")
    deadline = time.monotonic() + 60.0
    others = set()
    while len(received) < 2 * len(source) + 10:
        assert time.monotonic() < deadline and proc.poll() is None, f"{len(received)} messages arrived"
        executor.spin_once(timeout_sec=0.05)
        others.update(t for t in PLAYED if t != "/ft_sensor/wrench" and node.get_publishers_info_by_topic(t))
    result = proc.stop()
    assert result.signal_used == "SIGINT" and result.returncode == 0, proc.stderr_tail()
    assert [bytes(d) for d in received] == (source * 4)[:len(received)]  # pass after pass, in order
    assert not others  # --topics: nothing else was published
    assert "Interrupted" in proc.stdout_file.read_text()


def _clock_type():
    from rosgraph_msgs.msg import Clock

    return Clock


def _rosbags_qos(reliability: str, durability: str, depth: int):
    from rosbags.interfaces import Qos, QosDurability, QosHistory, QosLiveliness, QosReliability, QosTime

    never = QosTime(sec=0, nsec=0)
    return Qos(history=QosHistory.KEEP_LAST, depth=depth, reliability=QosReliability[reliability],
               durability=QosDurability[durability], deadline=never, lifespan=never,
               liveliness=QosLiveliness.AUTOMATIC, liveliness_lease_duration=never,
               avoid_ros_namespace_conventions=False)


def test_play_a_bag_written_by_rosbags(launch, ros_probe, tmp_path):
    """A foreign bag (rosbags, metadata v8, QoS as rmw enum numbers) plays every message's bytes
    to plain subscribers, each topic offered with the QoS it was recorded with."""
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore
    from sensor_msgs.msg import Temperature
    from std_msgs.msg import String

    store = get_typestore(Stores.ROS2_JAZZY)
    bag = tmp_path / "foreign"
    sent = {"/chatter": [], "/temperature": [], "/latched": []}
    with Writer(bag, version=8, storage_plugin=StoragePlugin.MCAP) as writer:
        conns = {
            "/chatter": writer.add_connection("/chatter", "std_msgs/msg/String", typestore=store,
                                              offered_qos_profiles=[_rosbags_qos("RELIABLE", "VOLATILE", 50)]),
            "/temperature": writer.add_connection("/temperature", "sensor_msgs/msg/Temperature", typestore=store,
                                                  offered_qos_profiles=[_rosbags_qos("RELIABLE", "VOLATILE", 50)]),
            "/latched": writer.add_connection("/latched", "std_msgs/msg/String", typestore=store,
                                              offered_qos_profiles=[_rosbags_qos("RELIABLE", "TRANSIENT_LOCAL", 1)]),
        }
        Str, Temp = store.types["std_msgs/msg/String"], store.types["sensor_msgs/msg/Temperature"]
        Header, Time = store.types["std_msgs/msg/Header"], store.types["builtin_interfaces/msg/Time"]

        def put(topic, msg, t):
            data = bytes(store.serialize_cdr(msg, msg.__msgtype__))
            writer.write(conns[topic], T0 + t, data)
            sent[topic].append(data)

        put("/latched", Str(data="config"), 0)
        for i in range(40):
            put("/chatter", Str(data=f"hello {i}"), i * 12_500_000)
            temp = Temp(header=Header(stamp=Time(sec=i, nanosec=7), frame_id="probe"), temperature=20.0 + i,
                        variance=0.5)
            put("/temperature", temp, i * 12_500_000 + 1)

    _context, node, executor = ros_probe
    received = {topic: [] for topic in sent}
    kinds = {"/chatter": String, "/temperature": Temperature, "/latched": String}
    for topic, kind in kinds.items():
        durability = DurabilityPolicy.TRANSIENT_LOCAL if topic == "/latched" else DurabilityPolicy.VOLATILE
        qos = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE, durability=durability)
        node.create_subscription(kind, topic, received[topic].append, qos, raw=True)
    proc = start_vuf(launch, tmp_path, "bag", "play", str(bag), "--rate", "1.5")
    offered = {}
    deadline = time.monotonic() + 60.0
    while time.monotonic() < deadline:
        executor.spin_once(timeout_sec=0.05)
        for topic in sent:
            infos = node.get_publishers_info_by_topic(topic)
            if infos and topic not in offered:
                offered[topic] = infos[0].qos_profile
        if proc.poll() is not None and all(len(received[t]) >= len(sent[t]) for t in sent):
            break
    text = finish(proc)
    got = {t: [bytes(d) for d in v] for t, v in received.items()}
    # rosbags wrote unpadded CDR; between processes the rmw may pad it (`on_the_wire`), nothing else.
    assert got in (sent, {t: [on_the_wire(d) for d in v] for t, v in sent.items()}), text
    assert any(len(d) % 4 for v in sent.values() for d in v)  # the two forms differ here
    assert offered["/chatter"].reliability == ReliabilityPolicy.RELIABLE
    assert offered["/chatter"].durability == DurabilityPolicy.VOLATILE
    assert offered["/latched"].durability == DurabilityPolicy.TRANSIENT_LOCAL
    # The bytes are real messages of the installed types, decoded by rclpy.
    temp = deserialize_message(got["/temperature"][3], Temperature)
    assert (temp.temperature, temp.header.frame_id, temp.header.stamp.sec) == (23.0, "probe", 3)


# -- info, metrics, plot, recover (no ROS graph needed) ------------------------------------------

def bag_verb(capsys, *argv: str) -> tuple:
    """(exit code, stdout, stderr) of `vuf bag ARGV`, in this process: these verbs need no ROS
    graph, and the play tests above run the real `vuf` executable."""
    parser = argparse.ArgumentParser(prog="vuf bag")
    bag_command.register(parser)
    args = parser.parse_args(list(argv))
    code = args.func(args)
    out = capsys.readouterr()
    return code, out.out, out.err


def run_cli(capsys, *argv: str) -> str:
    code, out, err = bag_verb(capsys, *argv)
    assert code == 0, err
    return out


def test_info_prints_the_counts_of_the_bag(tmp_path, capsys):
    from rosbags.rosbag2 import Reader

    bag = tmp_path / "run"
    source = write_graph_bag(bag, with_clock=True)
    text = run_cli(capsys, "info", str(bag))
    total = sum(map(len, source.values()))
    assert re.search(rf"^Messages:\s+{total}$", text, re.M)
    shown = dict(re.findall(r"Topic: (\S+) \| Type: \S+ \| Count: (\d+) \|", text))
    with Reader(bag) as reader:  # a second library's counts
        assert {c.topic: str(c.msgcount) for c in reader.connections} == shown
        assert reader.message_count == total
    assert {t: int(n) for t, n in shown.items()} == {t: len(v) for t, v in source.items()}
    assert f"Duration:          {STEPS * STEP_NS // 10**9}.000s" in text
    names = run_cli(capsys, "info", str(bag), "--topic-name").split()
    assert sorted(names) == sorted(source)


def force_bag(path: Path, f_r: float, tau: float, t_c: float, dt_ns: int, steps: int, custom=None) -> None:
    """f(t_k) = f_r (1 - e^{-(t_k - t_c)/tau}) after contact at t_c, 0 before: a first-order step."""
    with BagWriter(path, custom_data=custom) as writer:
        writer.add_graph_topics(["/ft_sensor/wrench"])
        for k in range(steps + 1):
            t = k * dt_ns * 1e-9
            f = f_r * (1.0 - math.exp(-(t - t_c) / tau)) if t > t_c else 0.0
            writer.write("/ft_sensor/wrench", serialize_message(m.wrench(k * dt_ns, (f, 0.0, 0.0))), k * dt_ns)


def test_metrics_of_a_first_order_step_are_the_closed_form(tmp_path, capsys):
    f_r, tau, t_c, dt, K = 5.0, 0.3, 1.0005, 0.003, 2001  # no threshold falls on a sample
    bag = tmp_path / "step"
    force_bag(bag, f_r, tau, t_c, 3_000_000, K, {"scenario": "plane", "strategy": "constant", "f_r": "5.0"})
    out = json.loads(run_cli(capsys, "metrics", str(bag)))
    assert (out["scenario"], out["strategy"], out["f_r"]) == ("plane", "constant", 5.0)
    k_c = math.floor(t_c / dt) + 1
    assert out["contact_time_s"] == pytest.approx(k_c * dt, abs=1e-12)
    force = out["force"]
    r = math.exp(-dt / tau)
    e = lambda k: f_r * math.exp(-(k * dt - t_c) / tau)  # noqa: E731 - error f_r - f at sample k
    # Settling band max(0.02 f_r, 0.1 N) = 0.1 N: e_k <= 0.1  <=>  t_k >= t_c + tau ln 50.
    assert force["settling_time_s"] == pytest.approx(math.ceil((t_c + tau * math.log(50)) / dt) * dt - k_c * dt,
                                                     abs=1e-9)
    k0 = math.ceil((k_c * dt + 2.0) / dt)  # errors over t >= contact + 2 s: a geometric series
    n = K + 1 - k0
    assert force["max_abs_error_N"] == pytest.approx(e(k0), rel=1e-9)
    assert force["rms_error_N"] == pytest.approx(e(k0) * math.sqrt((1 - r ** (2 * n)) / (n * (1 - r * r))), rel=1e-9)
    ka = math.ceil(0.8 * K)  # last 20 % of 0..K dt
    mm = K + 1 - ka
    assert force["steady_state_error_N"] == pytest.approx(e(ka) * (1 - r ** mm) / (mm * (1 - r)), rel=1e-9)
    assert force["overshoot_N"] == 0.0
    # --f-r moves every error by the same constant: steady state by exactly f_r' - f_r.
    lower = json.loads(run_cli(capsys, "metrics", str(bag), "--f-r", "4.0"))
    assert lower["f_r"] == 4.0
    assert lower["force"]["steady_state_error_N"] == pytest.approx(force["steady_state_error_N"] - 1.0, rel=1e-9)


def test_plot_writes_the_pngs(tmp_path, capsys):
    bag = tmp_path / "incline_vuf_mraic" / "bag"
    force_bag(bag, 5.0, 0.2, 0.5, 5_000_000, 400)
    out = tmp_path / "figs"
    printed = run_cli(capsys, "plot", str(bag), "--out", str(out)).split()
    assert sorted(Path(p).name for p in printed) == ["force.png", "impedance.png", "position.png"]
    for name in printed:
        image = imread(name)
        assert image.ndim == 3 and image.shape[0] > 100 and image.shape[1] > 100
        assert image.std() > 0  # something is drawn
    assert run_names(bag, {}) == ("incline", "vuf_mraic")


def test_run_names_from_custom_data_or_folder(tmp_path):
    (tmp_path / "sine-ftsmc").mkdir()
    assert run_names(tmp_path / "sine-ftsmc", {}) == ("sine", "ftsmc")
    assert run_names(tmp_path / "sine-ftsmc", {"scenario": "plane", "strategy": "constant"}) == ("plane", "constant")
    (tmp_path / "mybag").mkdir()
    assert run_names(tmp_path / "mybag", {}) == ("mybag", "unknown")


def chunk_truth(mcap_path: Path, cut: int) -> list:
    """(topic, log time, data) of every message in chunks that end at or before `cut`, from the
    intact file's chunk index."""
    with open(mcap_path, "rb") as handle:
        summary = SeekingReader(handle).get_summary()
        kept = []
        for index in sorted(summary.chunk_indexes, key=lambda c: c.chunk_start_offset):
            if index.chunk_start_offset + index.chunk_length > cut:
                break
            handle.seek(index.chunk_start_offset + 1 + 8)
            for record in breakup_chunk(Chunk.read(ReadDataStream(handle))):
                if isinstance(record, Message):
                    kept.append((summary.channels[record.channel_id].topic, record.log_time, record.data))
    return kept


def test_recover_a_file_cut_at_60_percent(tmp_path, capsys):
    bag = tmp_path / "full"
    write_graph_bag(bag)
    intact = bag / "full_0.mcap"
    data = intact.read_bytes()
    cut = int(len(data) * 0.6)
    (tmp_path / "cut.mcap").write_bytes(data[:cut])
    text = run_cli(capsys, "recover", str(tmp_path / "cut.mcap"), "-o", str(tmp_path / "fixed.mcap"))
    expected = chunk_truth(intact, cut)
    assert len(expected) > 100
    with open(tmp_path / "fixed.mcap", "rb") as handle:
        reader = SeekingReader(handle)
        summary = reader.get_summary()
        got = [(c.topic, msg.log_time, msg.data) for _, c, msg in reader.iter_messages(log_time_order=False)]
    assert got == expected and summary.statistics.message_count == len(expected)
    assert re.search(rf"^Messages:\s+{len(expected)}$", text, re.M) and "truncated" in text
    # Never overwrites: a second run into the same file fails and names it.
    code, _out, err = bag_verb(capsys, "recover", str(tmp_path / "cut.mcap"), "-o", str(tmp_path / "fixed.mcap"))
    assert code == 1 and "fixed.mcap" in err and "not overwriting" in err


def test_recover_a_bag_directory_gives_a_bag_rosbags_opens(tmp_path, capsys):
    from rosbags.rosbag2 import Reader

    bag = tmp_path / "crashed"
    write_graph_bag(bag)
    mcap_file = bag / "crashed_0.mcap"
    intact = tmp_path / "intact.mcap"
    intact.write_bytes(mcap_file.read_bytes())
    cut = int(intact.stat().st_size * 0.6)
    mcap_file.write_bytes(intact.read_bytes()[:cut])
    run_cli(capsys, "recover", str(bag))
    fixed = tmp_path / "crashed_recovered"
    expected = chunk_truth(intact, cut)
    with Reader(fixed) as reader:
        assert reader.message_count == len(expected)
        rows = [(c.topic, t, bytes(d)) for c, t, d in reader.messages()]
    for topic in {row[0] for row in expected}:
        assert [r for r in rows if r[0] == topic] == [r for r in expected if r[0] == topic]
    assert TOPICS["/ft_sensor/wrench"].type in run_cli(capsys, "info", str(fixed))
