"""`vuf run`: the ros and core backends give the same bags; nothing the nodes publish is lost;
the paper's incline numbers; a node that dies fails the run naming it."""
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import yaml
from rosbags.highlevel import AnyReader

from vuf_bringup import scenario as scenarios
from vuf_bringup.bag.reader import BagReader
from vuf_bringup.bag.series import load_series
from vuf_bringup.core_backend import run_core
from vuf_bringup.orchestrator import STEPPED_TOPICS, GraphRun
from vuf_bringup.runner import run_scenario
from vuf_msgs_py import topics

SHORT = 2.0  # s of sim time: contact (constant ~0.08 s; vuf_mraic, ftsmc search at <= 1 cm/s: up to 1.4 s on the receding sine) and its transient
VUF = str(Path(sys.executable).with_name("vuf"))


def _expected_counts(steps: int, dt: float) -> dict:
    every = int(round(1.0 / dt))
    counts = {name: steps for name in STEPPED_TOPICS}
    counts[topics.ROBOT_DESCRIPTION] = 1
    counts[topics.DIAGNOSTICS] = len(range(0, steps, every)) + 1  # periodic + the final report
    return counts


@pytest.mark.parametrize("strategy", ["constant", "vuf_mraic", "ftsmc"])
@pytest.mark.parametrize("name", scenarios.shipped())
def test_ros_and_core_backends_equal(name, strategy, tmp_path, ros_domain):
    _assert_backends_equal(scenarios.load(name, strategy=strategy, duration=SHORT), tmp_path, ros_domain)


# a real sensor (issue 18): six-axis bias, a 0.5 kg tool, noise and a random-walk drift; the
# controller zeroes at start-up and compensates the tool from the /ee_pose paired by stamp
REAL_SENSOR = ["sensor.bias=[0.5, -0.3, 0.8, 0.02, -0.01, 0.03]", "sensor.tool_mass=0.5",
               "sensor.tool_com=[0.01, 0.0, 0.05]", "sensor.noise_std=0.02", "sensor.seed=7",
               "sensor.drift_walk=[0.01, 0.01, 0.01, 0.001, 0.001, 0.001]",
               "ft.tool_mass=0.5", "ft.tool_com=[0.01, 0.0, 0.05]"]


def test_ros_and_core_backends_equal_with_a_real_sensor(tmp_path, ros_domain):
    sc = scenarios.load("incline", REAL_SENSOR, strategy="vuf_mraic", duration=SHORT)
    _assert_backends_equal(sc, tmp_path, ros_domain)
    a = load_series(BagReader(tmp_path / "ros" / "bag"))
    assert np.max(np.abs(a["force"] - a["force_true"])) > 0.4, "the reading is biased"
    assert a["ft_zeroings"][-1] == 1.0 and abs(a["ft_bias_fx"][-1] - 0.5) < 0.02, "zeroed at start-up"


@pytest.mark.parametrize("name", scenarios.shipped())
def test_ros_and_core_backends_equal_on_the_ur5e(name, tmp_path, ros_domain):
    """The UR5e (damped-least-squares IK, its own PID defaults): both backends build the inner
    loop from the same URDF text, and ik_pid gets it as its robot_description parameter."""
    sc = scenarios.load(name, ["plant.arm=ur5e"], strategy="vuf_mraic", duration=SHORT)
    _assert_backends_equal(sc, tmp_path, ros_domain)


def _assert_backends_equal(sc, tmp_path, ros_domain) -> None:
    ros = GraphRun(sc, tmp_path / "ros", domain_id=ros_domain).run()
    assert ros.lost == {}, f"the orchestrator reports recorder losses {ros.lost}"
    core = run_core(sc, tmp_path / "core")
    a, b = load_series(ros.bag_dir), load_series(core.bag_dir)
    assert len(a["force"]) == len(b["force"]) == sc.steps
    assert np.array_equal(a["t"], b["t"])
    assert np.max(np.abs(a["force"] - b["force"])) <= 1e-9
    assert np.max(np.abs(a["force"])) > 0.1, "the short run must reach contact"
    assert len(a["force_true"]) == sc.steps and np.max(np.abs(a["force_true"] - b["force_true"])) <= 1e-9
    for key in ("offset_x", "d", "k", "ee_x", "x_e"):
        assert len(a[key]) == len(b[key]) and np.max(np.abs(a[key] - b[key])) <= 1e-9, key
    # rosbags (not our writer's library) reads the ros-backend bag: topics, types, counts
    with AnyReader([ros.bag_dir]) as reader:
        seen = {c.topic: (c.msgtype, c.msgcount) for c in reader.connections}
    expected = _expected_counts(sc.steps, sc.run.dt)
    assert set(seen) == set(topics.TOPICS)
    for name_, (msgtype, count) in seen.items():
        assert msgtype == topics.TOPICS[name_].type
        assert count == expected[name_], f"{name_}: {count} recorded, {expected[name_]} published"
    _assert_bags_equal(ros.bag_dir, core.bag_dir)


# what only one backend can say in its diagnostics: how arm_sim stepped and was scheduled, and
# the graph's measured wrench->torque latency
BACKEND_KEYS = {"mode", "scheduling", "latency_p50_ms", "latency_p99_ms", "latency_samples",
                "windows", "overloaded_windows", "worst_window_in_time"}  # real-time stepping health (issue 17)


def _messages(bag_dir: Path) -> dict:
    """{topic: [(log time ns, bytes), ...]} in file order, read with the mcap library."""
    from mcap.reader import make_reader

    out: dict = {}
    for path in sorted(Path(bag_dir).glob("*.mcap")):
        with open(path, "rb") as handle:
            for _schema, channel, message in make_reader(handle).iter_messages(log_time_order=False):
                out.setdefault(channel.topic, []).append((message.log_time, bytes(message.data)))
    return out


def _diagnostics(data: bytes) -> list:
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.serialization import deserialize_message

    msg = deserialize_message(data, DiagnosticArray)
    return [(msg.header.stamp.sec, msg.header.stamp.nanosec, s.name, s.level, s.message,
             {kv.key: kv.value for kv in s.values if kv.key not in BACKEND_KEYS}) for s in msg.status]


def _assert_bags_equal(ros_bag: Path, core_bag: Path) -> None:
    """Message for message, log times included (issue 16): the same bytes on every stepped
    topic and /clock; the same URDF; the same diagnostics but for BACKEND_KEYS."""
    from rclpy.serialization import deserialize_message
    from std_msgs.msg import String

    a, b = _messages(ros_bag), _messages(core_bag)
    assert set(a) == set(b) == set(topics.TOPICS)
    for topic in sorted(a):
        times_a, times_b = [t for t, _ in a[topic]], [t for t, _ in b[topic]]
        assert times_a == times_b, f"{topic}: log times differ, first at index " \
            f"{next(i for i, (x, y) in enumerate(zip(times_a + [None], times_b + [None])) if x != y)}"
        if topic == topics.DIAGNOSTICS:
            assert [_diagnostics(d) for _, d in a[topic]] == [_diagnostics(d) for _, d in b[topic]]
        elif topic == topics.ROBOT_DESCRIPTION:
            assert [deserialize_message(d, String) for _, d in a[topic]] == \
                [deserialize_message(d, String) for _, d in b[topic]]
        else:
            assert a[topic] == b[topic], f"{topic}: message bytes differ"


@pytest.mark.timeout(900)  # two 25 s core runs: 2 min beside two busy loops, over 5 min in a loaded suite
def test_incline_paper_numbers(tmp_path):
    """Constant impedance d = 350 settles at 6.8 +- 0.2 N (f_ss = f_r - d*x_e' = 5 + 1.8);
    VUF-MRAIC reaches |steady-state error| <= 0.05 N (core backend: equal to ros, above)."""
    constant = scenarios.load("incline", ["controller.d=350"], strategy="constant")
    m = run_scenario(constant, "core", tmp_path / "constant", figures=False).metrics
    f_final = constant.task.f_r - m["force"]["steady_state_error_N"]
    assert abs(f_final - 6.8) <= 0.2, f"constant d=350 settles at {f_final:.3f} N"
    vuf = scenarios.load("incline", strategy="vuf_mraic")
    m = run_scenario(vuf, "core", tmp_path / "vuf", figures=False).metrics
    assert abs(m["force"]["steady_state_error_N"]) <= 0.05, m["force"]
    assert json.loads((tmp_path / "vuf" / "metrics.json").read_text())["strategy"] == "vuf_mraic"


def _recorded(metadata: Path, topic: str) -> int:
    if not metadata.exists():
        return 0
    info = yaml.safe_load(metadata.read_text()) or {}
    for entry in info.get("rosbag2_bagfile_information", {}).get("topics_with_message_count", []):
        if entry["topic_metadata"]["name"] == topic:
            return int(entry["message_count"])
    return 0


@pytest.mark.parametrize("victim", ["arm_sim", "impedance_controller", "ik_pid", "mcap_recorder"])
def test_killed_node_fails_the_run(victim, tmp_path, ros_domain, node_children, stop_vuf_run):
    out = tmp_path / "run"
    proc = subprocess.Popen([VUF, "run", "plane", "--duration", "120", "--out", str(out)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=dict(os.environ))
    try:
        deadline = time.monotonic() + 90.0
        meta = out / "bag" / "metadata.yaml"
        pids = {}
        # running = all four nodes up and the recorder has flushed a chunk of stepped messages
        while time.monotonic() < deadline and not (len(pids) == 4 and _recorded(meta, topics.WRENCH) > 0):
            assert proc.poll() is None, proc.communicate()
            pids = node_children(proc.pid)
            time.sleep(0.1)  # polling the process table and a file, not synchronising messages
        assert len(pids) == 4, pids
        os.kill(pids[victim], signal.SIGKILL)
        # 30 s: the run noticed the death (else it ran its 120 s, or its 60 s stall timeout); how
        # fast it stops (the 3 s promise) is bench/bench_stop.py's: beside two busy loops it took 3.7 s
        _stdout, stderr = proc.communicate(timeout=30)
    finally:
        stop_vuf_run(proc)
    assert proc.returncode != 0
    assert f"node '{victim}' died" in stderr, stderr[-2000:]
    log = out / "logs" / f"{victim}.log"  # the dead node's whole log stays with the run, named
    assert f"(the whole log: {log})" in stderr, stderr[-2000:]
    assert sorted(p.name for p in (out / "logs").iterdir()) == sorted(f"{name}.log" for name in pids)
    # every node's log, not the victim's alone (arm_sim logs nothing of its own before the end)
    assert "[mcap_recorder]: recording" in (out / "logs" / "mcap_recorder.log").read_text()
    for node, pid in pids.items():  # every node was stopped and reaped
        with pytest.raises(ProcessLookupError):
            os.kill(pid, 0)
    messages = list(BagReader(out / "bag").raw_messages())  # the bag written so far opens
    assert len(messages) > 0
