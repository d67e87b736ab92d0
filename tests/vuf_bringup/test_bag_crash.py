"""A BagWriter process killed with SIGKILL leaves a bag readable up to its last chunk, and
loses at most the open chunk; recover() makes it an indexed bag rosbags opens."""
from __future__ import annotations

import math
import os
import signal
import subprocess
import sys
import textwrap
import time

import pytest
import yaml
from mcap.reader import SeekingReader

from vuf_bringup.bag import BagReader, bag_info, read_messages, recover_bag

CHUNK = 4096
CHILD = textwrap.dedent("""
    import sys, time
    from rclpy.serialization import serialize_message
    from std_msgs.msg import Float64MultiArray
    from vuf_bringup.bag import BagWriter, WriterOptions

    path, count, compression = sys.argv[1], int(sys.argv[2]), sys.argv[3]
    writer = BagWriter(path, WriterOptions(chunk_size={chunk}, flush_interval_s=0.0, compression=compression))
    writer.add_topic("/impedance/state", "std_msgs/msg/Float64MultiArray")
    i = 0
    while count < 0 or i < count:
        msg = Float64MultiArray()
        msg.data = [float(i), 2.0 * i, -1.0]
        writer.write("/impedance/state", serialize_message(msg), 1000 + i * 2_000_000, i * 2_000_000)
        i += 1
        if i == count:
            print("written", i, writer.flushed_counts["/impedance/state"], flush=True)
    time.sleep(600)  # never closes: the parent kills it
""").format(chunk=CHUNK)


def record_size():
    """Bytes one child message takes in a chunk: message record overhead + its CDR."""
    from rclpy.serialization import serialize_message
    from std_msgs.msg import Float64MultiArray

    msg = Float64MultiArray()
    msg.data = [0.0, 0.0, -1.0]
    return 31 + len(serialize_message(msg))


RECORD = record_size()


def spawn(path, count, compression):
    return subprocess.Popen([sys.executable, "-c", CHILD, str(path), str(count), compression],
                            stdout=subprocess.PIPE, text=True, env=dict(os.environ))


def kill(proc):
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait(timeout=10)
    proc.stdout.close()
    assert proc.returncode == -signal.SIGKILL


def values(path):
    return [m.decoded.data[0] for m in read_messages(path)]


def assert_not_indexed(mcap_path):
    with open(mcap_path, "rb") as handle:
        with pytest.raises(Exception):
            SeekingReader(handle).get_summary()


def test_killed_after_writing_loses_at_most_the_open_chunk(tmp_path):
    total = 1000
    bag = tmp_path / "crashed"
    proc = spawn(bag, total, "zstd")
    try:
        line = proc.stdout.readline().split()
    finally:
        kill(proc)
    assert line[:2] == ["written", str(total)], line
    flushed = int(line[2])
    assert_not_indexed(bag / "crashed_0.mcap")
    assert BagReader(bag).topics() == {"/impedance/state": "std_msgs/msg/Float64MultiArray"}
    got = values(bag)
    # Every message of the finished chunks, in order, nothing else.
    assert got == [float(i) for i in range(flushed)]
    lost = total - len(got)
    assert 0 <= lost < math.ceil(CHUNK / RECORD)
    assert flushed > total // 2
    meta = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert meta["message_count"] == flushed
    info = bag_info(bag)
    assert info["truncated"] and info["message_count"] == flushed


@pytest.mark.parametrize("compression", ["none", "lz4"])
def test_killed_while_writing_keeps_a_readable_prefix(tmp_path, compression):
    # Uncompressed chunks cut short would still parse as records: only whole chunks may count.
    bag = tmp_path / "busy"
    proc = spawn(bag, -1, compression)
    mcap_path = bag / "busy_0.mcap"
    try:
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline:
            if mcap_path.exists() and mcap_path.stat().st_size > 20 * CHUNK:
                break
            time.sleep(0.01)
    finally:
        kill(proc)
    assert mcap_path.stat().st_size > 20 * CHUNK
    got = values(bag)
    assert got == [float(i) for i in range(len(got))] and len(got) > 0
    # metadata.yaml follows the chunks it describes: never ahead, at most one chunk behind.
    meta = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert 0 <= len(got) - meta["message_count"] <= math.ceil(CHUNK / RECORD)

    fixed = tmp_path / "fixed"
    report = recover_bag(bag, fixed)
    assert report.messages == len(got) and not report.complete
    assert BagReader(fixed).indexed and values(fixed) == got
    from rosbags.rosbag2 import Reader

    with Reader(fixed) as reader:
        assert reader.message_count == len(got)
        assert [c.msgcount for c in reader.connections] == [len(got)]
