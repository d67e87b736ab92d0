"""`vuf run --composed`: the graph's four nodes in one process (vuf_bringup.container). The bag
equals the core backend's byte for byte, as the four processes' does; SIGINT closes it
completely; a container that dies fails the run naming it; real time and bad node names are
refused with the reason."""
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml
from mcap.reader import make_reader

from vuf_bringup import scenario as scenarios
from vuf_bringup.bag.reader import BagReader
from vuf_bringup.core_backend import run_core
from vuf_bringup.orchestrator import CONTAINER, NODES, STEPPED_TOPICS, GraphRun
from vuf_bringup.runner import run_scenario, summary
from vuf_msgs_py import topics

BIN = Path(sys.executable).parent
SHORT = 2.0  # s of sim time: contact and its transient (tests/vuf_bringup/test_run_backends.py)


def _messages(bag: Path, topic: str) -> list:
    return [(m.log_time_ns, bytes(m.raw)) for m in BagReader(bag).messages([topic])]


@pytest.mark.parametrize("overrides", [[], ["plant.arm=ur5e"]], ids=["kong_huang", "ur5e"])
def test_composed_bag_equals_the_core_backend(overrides, tmp_path, ros_domain):
    sc = scenarios.load("incline", overrides, strategy="vuf_mraic", duration=SHORT)
    outcome = run_scenario(sc, "ros", tmp_path / "composed", figures=False, composed=True)
    core = run_core(sc, tmp_path / "core")
    for topic in STEPPED_TOPICS:
        ours = _messages(outcome.bag_dir, topic)
        assert len(ours) == sc.steps and ours == _messages(core.bag_dir, topic), topic
    metrics = json.loads((tmp_path / "composed" / "metrics.json").read_text())
    assert metrics["graph"] == "composed" and metrics["backend"] == "ros" and metrics["recorder_lost"] == {}
    assert metrics["protective_stops"] == 0
    assert "backend ros (composed: one process)" in summary(outcome).splitlines()[0]


def test_a_composed_graph_refuses_real_time(tmp_path):
    sc = scenarios.load("incline", ["mode=realtime"], strategy="vuf_mraic", duration=SHORT)
    with pytest.raises(ValueError, match="lockstep only"):
        GraphRun(sc, tmp_path, composed=True)


@pytest.mark.parametrize("args, said", [(["--backend", "core"], "it needs --backend ros"),
                                       (["--set", "mode=realtime"], "lockstep only; this scenario runs realtime")])
def test_vuf_run_refuses_composed_before_anything_runs(args, said, tmp_path):
    done = subprocess.run([str(BIN / "vuf"), "run", "incline", *args, "--composed", "--out", str(tmp_path / "run")],
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 2 and said in done.stderr, done.stderr
    assert not (tmp_path / "run").exists(), "refused before anything ran"


@pytest.mark.parametrize("names, said", [([], "name the nodes"), (["arm_sim", "planner"], "unknown node planner"),
                                         (["ik_pid", "ik_pid"], "ik_pid named twice")])
def test_the_container_refuses_bad_node_names(names, said):
    done = subprocess.run([str(BIN / CONTAINER), *names, "--ros-args", "--log-level", "warn"],
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 2 and said in done.stderr, done.stderr
    assert "mcap_recorder, impedance_controller, ik_pid, arm_sim" in done.stderr or said.endswith("twice")


def _recorded(bag: Path, topic: str) -> int:
    meta = bag / "metadata.yaml"
    if not meta.exists():
        return 0
    info = (yaml.safe_load(meta.read_text()) or {}).get("rosbag2_bagfile_information", {})
    return sum(int(t["message_count"]) for t in info.get("topics_with_message_count", [])
               if t["topic_metadata"]["name"] == topic)


def _start_long_run(out: Path, node_children):
    proc = subprocess.Popen([str(BIN / "vuf"), "run", "plane", "--composed", "--duration", "120", "--out", str(out)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 90.0
    pids = {}
    # running = the container up and the recorder has flushed a chunk of stepped messages
    while not (CONTAINER in pids and _recorded(out / "bag", topics.WRENCH) > 0):
        assert time.monotonic() < deadline, f"the run did not get going: {pids}"
        assert proc.poll() is None, proc.communicate()
        pids = node_children(proc.pid)
        time.sleep(0.1)  # polling the process table and a file, not synchronising messages
    assert set(pids) == {CONTAINER}, f"one process holds the four nodes: {pids}"
    return proc, pids[CONTAINER]


def test_sigint_to_a_composed_run_closes_the_bag(tmp_path, ros_domain, node_children, stop_vuf_run):
    out = tmp_path / "run"
    proc, pid = _start_long_run(out, node_children)
    try:
        proc.send_signal(signal.SIGINT)
        _stdout, stderr = proc.communicate(timeout=60)
    finally:
        stop_vuf_run(proc)
    assert proc.returncode == 130, stderr[-2000:]
    assert f"interrupted: stopped {CONTAINER} ({', '.join(NODES)}) (SIGINT)" in stderr, stderr[-2000:]
    with pytest.raises(ProcessLookupError):
        os.kill(pid, 0)
    with open(out / "bag" / "bag_0.mcap", "rb") as handle:  # closed: summary and indexes written
        summary = make_reader(handle).get_summary()
    assert summary is not None and summary.chunk_indexes
    counts = {summary.channels[c].topic: n for c, n in summary.statistics.channel_message_counts.items()}
    assert counts[topics.WRENCH] > 0 and counts[topics.TORQUE_CMD] > 0


def test_a_killed_container_fails_the_run_naming_it(tmp_path, ros_domain, node_children, stop_vuf_run):
    out = tmp_path / "run"
    proc, pid = _start_long_run(out, node_children)
    try:
        os.kill(pid, signal.SIGKILL)
        _stdout, stderr = proc.communicate(timeout=60)
    finally:
        stop_vuf_run(proc)
    assert proc.returncode != 0
    assert f"node '{CONTAINER} ({', '.join(NODES)})' died (exit code -9)" in stderr, stderr[-2000:]
    assert len(list(BagReader(out / "bag").raw_messages())) > 0, "the bag written so far opens"


def test_the_compare_table_says_which_graph_ran():
    from types import SimpleNamespace

    from vuf_bringup.commands.compare import metrics_table

    force = dict.fromkeys(("steady_state_error_N", "rms_error_N", "max_abs_error_N", "overshoot_N",
                           "settling_time_s"), 0.0)
    runs = [SimpleNamespace(metrics={"strategy": "vuf_mraic", "backend": backend, "real_time_factor": 1.0,
                                     "force": force, **extra})
            for backend, extra in (("ros", {"graph": "composed"}), ("ros", {"graph": "processes"}), ("core", {}))]
    rows = metrics_table(runs).splitlines()[2:]
    assert [row.split(" | ")[1] for row in rows] == ["ros (composed)", "ros", "core"]
