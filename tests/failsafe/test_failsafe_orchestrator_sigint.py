"""SIGINT to a running `vuf run` (the ros backend, four node processes): the orchestrator stops
every node (within 3 s: measured by bench/bench_stop.py, not here), the run exits 130, and the bag is complete: an indexed MCAP with its
summary and rosbag2 metadata record, and a final metadata.yaml whose counts are what the
file holds, which rosbags opens. (A node that dies is test_killed_node_fails_the_run in
tests/vuf_bringup/test_run_backends.py.)"""
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import yaml
from mcap.reader import make_reader
from rosbags.highlevel import AnyReader

from vuf_msgs_py import topics

VUF = str(Path(sys.executable).with_name("vuf"))
NODES = ("arm_sim", "impedance_controller", "ik_pid", "mcap_recorder")


def _metadata(bag: Path) -> dict:
    info = yaml.safe_load((bag / "metadata.yaml").read_text()) or {}
    return info.get("rosbag2_bagfile_information", {})


def _recorded(bag: Path, topic: str) -> int:
    if not (bag / "metadata.yaml").exists():
        return 0
    for entry in _metadata(bag).get("topics_with_message_count", []):
        if entry["topic_metadata"]["name"] == topic:
            return int(entry["message_count"])
    return 0


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    return True


def test_sigint_stops_every_node_and_leaves_a_complete_bag(tmp_path, ros_domain, node_children, stop_vuf_run):
    # ros_domain: a domain of this test's own; in ROS's default domain 0 a graph another test
    # (another pytest worker) runs there made this run refuse to start ("already runs mcap_recorder")
    out = tmp_path / "run"
    bag = out / "bag"
    proc = subprocess.Popen([VUF, "run", "plane", "--duration", "120", "--out", str(out)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 90.0
        pids = {}
        # running = all four nodes up and the recorder has finished a chunk of stepped messages
        while not (len(pids) == 4 and _recorded(bag, topics.WRENCH) > 0):
            assert time.monotonic() < deadline, f"the run did not get going: {pids}"
            assert proc.poll() is None, proc.communicate()
            pids = node_children(proc.pid)
            time.sleep(0.1)  # polling the process table and a file, not synchronising messages
        proc.send_signal(signal.SIGINT)
        sent = time.monotonic()
        gone = None
        # a hang guard: the orchestrator, not this test's clean-up, stops the nodes; how fast
        # (the 3 s promise) is bench/bench_stop.py's, which a loaded machine must not fail here
        while gone is None and time.monotonic() < sent + 30.0:
            if not any(_alive(pid) for pid in pids.values()):
                gone = time.monotonic() - sent
            time.sleep(0.02)
        _stdout, stderr = proc.communicate(timeout=30)
    finally:
        stop_vuf_run(proc)
    assert gone is not None, "nodes still running 30 s after SIGINT"
    assert proc.returncode == 130, (proc.returncode, stderr[-2000:])
    assert "interrupted: stopped" in stderr and all(name in stderr for name in NODES), stderr[-2000:]
    # The bag is complete: summary, indexes and the rosbag2 metadata record at the end of the file.
    mcap_path = bag / "bag_0.mcap"
    with open(mcap_path, "rb") as handle:
        reader = make_reader(handle)
        summary = reader.get_summary()
        assert summary is not None and summary.statistics is not None and summary.chunk_indexes
        assert any(m.name == "rosbag2" for m in reader.iter_metadata())
        in_file = summary.statistics.channel_message_counts
        by_topic = {summary.channels[cid].topic: n for cid, n in in_file.items()}
    info = _metadata(bag)
    listed = {t["topic_metadata"]["name"]: t["message_count"] for t in info["topics_with_message_count"]}
    assert {k: v for k, v in listed.items() if v} == {k: v for k, v in by_topic.items() if v}, stderr[-2000:]
    assert info["message_count"] == sum(by_topic.values()) > 0
    with AnyReader([bag]) as anyreader:
        counts = {c.topic: c.msgcount for c in anyreader.connections}
        read = sum(1 for _ in anyreader.messages())
    assert read == info["message_count"]
    assert counts[topics.WRENCH] > 0 and counts[topics.TORQUE_CMD] > 0
