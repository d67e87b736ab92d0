"""BagWriterProcess: the same bag as BagWriter from the same calls, written by a child process;
its failures raise in the parent with the child's error, and a parent that dies leaves a closed,
readable bag with every batch the child received."""
import os
import signal
import subprocess
import sys
import textwrap

import pytest

from vuf_bringup.bag.metadata import read_metadata_yaml
from vuf_bringup.bag.reader import BagReader
from vuf_bringup.bag.writer import BagWriter
from vuf_bringup.bag.writer_process import BATCH_MESSAGES, BagWriterError, BagWriterProcess
from vuf_msgs_py import cdr, topics


def _traffic(steps: int):
    """(topic, bytes, log time) of `steps` steps of three of the graph's topics."""
    for k in range(steps):
        t_ns = k * 2_000_000
        yield topics.WRENCH, cdr.wrench_stamped(t_ns, (0.1 * k, 0.0, -1.0), (0.0, 0.0, 0.0)), t_ns
        yield topics.CLOCK_TOPIC, cdr.clock(t_ns), t_ns
        yield topics.OFFSET, cdr.vector3_stamped(t_ns, (1e-5 * k, 0.0, 0.0)), t_ns


def _contents(bag_dir):
    return [(m.topic, m.log_time_ns, m.raw) for m in BagReader(bag_dir).messages(decode=False)]


def test_same_bag_as_the_writer_in_process(tmp_path):
    steps = 3 * BATCH_MESSAGES // 3 + 500  # several batches and a partial one
    direct = BagWriter(tmp_path / "direct")
    direct.add_graph_topics()
    child = BagWriterProcess(tmp_path / "child")
    child.add_graph_topics()
    for topic, data, t_ns in _traffic(steps):
        direct.write(topic, data, t_ns)
        child.write(topic, data, t_ns)
    direct.close()
    child.close()
    assert child.counts == direct.counts
    assert child.counts[topics.WRENCH] == steps
    got, want = _contents(tmp_path / "child"), _contents(tmp_path / "direct")
    assert len(got) == 3 * steps and got == want
    assert _counts_on_disk(tmp_path / "child") == _counts_on_disk(tmp_path / "direct")


def _counts_on_disk(bag_dir):
    info = read_metadata_yaml(bag_dir)
    return {t["topic_metadata"]["name"]: t["message_count"] for t in info["topics_with_message_count"]}


def test_refuses_what_the_writer_refuses(tmp_path):
    (tmp_path / "full").mkdir()
    (tmp_path / "full" / "x").write_text("")
    with pytest.raises(FileExistsError):
        BagWriterProcess(tmp_path / "full")
    writer = BagWriterProcess(tmp_path / "bag")
    with pytest.raises(KeyError, match="/no_such_topic"):
        writer.write("/no_such_topic", b"", 0)
    writer.close()
    with pytest.raises(RuntimeError, match="closed"):
        writer.write(topics.CLOCK_TOPIC, cdr.clock(0), 0)


def test_an_error_in_the_child_raises_in_the_parent(tmp_path):
    writer = BagWriterProcess(tmp_path / "bag")
    writer.write(topics.CLOCK_TOPIC, "not bytes", 0)  # mcap cannot write a str
    with pytest.raises(BagWriterError, match="bag writer process .* failed: .*Error"):
        writer.close()


def test_a_killed_child_raises_in_the_parent(tmp_path):
    writer = BagWriterProcess(tmp_path / "bag")
    writer.wait_ready()
    os.kill(writer.pid, signal.SIGKILL)
    with pytest.raises(BagWriterError, match="exit|closed the pipe|cannot send"):
        for topic, data, t_ns in _traffic(2 * BATCH_MESSAGES):
            writer.write(topic, data, t_ns)
        writer.close()


def test_ctrl_c_to_the_group_leaves_the_closing_to_the_parent(tmp_path):
    writer = BagWriterProcess(tmp_path / "bag")
    writer.wait_ready()
    os.kill(writer.pid, signal.SIGINT)
    for topic, data, t_ns in _traffic(100):
        writer.write(topic, data, t_ns)
    writer.close()
    assert len(_contents(tmp_path / "bag")) == 300


def test_a_dead_parent_leaves_a_closed_bag_with_what_was_sent(tmp_path):
    script = textwrap.dedent(f"""
        import os, sys
        sys.path.insert(0, {os.path.dirname(__file__)!r})
        from test_bag_writer_process import _traffic
        from vuf_bringup.bag.writer_process import BagWriterProcess, BATCH_MESSAGES
        writer = BagWriterProcess({str(tmp_path / "bag")!r})
        writer.wait_ready()
        for topic, data, t_ns in _traffic(BATCH_MESSAGES):  # 3 batches sent
            writer.write(topic, data, t_ns)
        print(writer.pid, flush=True)
        os._exit(1)  # no close: as a crash
    """)
    parent = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=60)
    assert parent.returncode == 1, parent.stderr
    child_pid = int(parent.stdout.split()[0])
    deadline_ok = _wait_gone(child_pid, 30.0)
    assert deadline_ok, "the writer process outlived its parent by 30 s"
    assert len(_contents(tmp_path / "bag")) == 3 * BATCH_MESSAGES


def _wait_gone(pid: int, timeout: float) -> bool:
    import time

    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        try:
            os.kill(pid, 0)
        except ProcessLookupError:
            return True
        time.sleep(0.05)  # polling a pid we cannot wait on (not our child)
    return False
