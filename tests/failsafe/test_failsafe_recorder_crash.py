"""mcap_recorder as a real process, recording what this test publishes (/clock and a numbered
wrench per 2 ms of sim time): SIGKILL mid-run leaves a bag readable up to its last finished
chunk, every message the recorder had reported flushed is in it, in order, none missing, and
`recover_bag` makes it a bag rosbags opens; SIGTERM leaves a complete bag."""
import json
import signal
import time

import yaml

from geometry_msgs.msg import WrenchStamped
from mcap.reader import make_reader
from rosbags.highlevel import AnyReader
from rosgraph_msgs.msg import Clock
from std_srvs.srv import Trigger

from vuf_bringup.bag import BagReader, recover_bag
from vuf_msgs_py import messages, topics
from vuf_msgs_py.qos import qos_for

DT_NS = 2_000_000
RECORD = ["-p", "topics:=['/clock', '/ft_sensor/wrench']", "-p", "chunk_size:=4096", "-p", "flush_interval_s:=0.1"]


def _spin_until(executor, predicate, timeout, what):
    deadline = time.monotonic() + timeout
    while not predicate():
        assert time.monotonic() < deadline, f"timed out waiting for {what}"
        executor.spin_once(timeout_sec=0.01)


class Feed:
    """Publishes step k: /clock at k*dt, then a wrench with force.x = k."""

    def __init__(self, node, executor) -> None:
        self.node, self.executor, self.k = node, executor, 0
        self.clock = node.create_publisher(Clock, topics.CLOCK_TOPIC, qos_for(topics.CLOCK_TOPIC))
        self.wrench = node.create_publisher(WrenchStamped, topics.WRENCH, qos_for(topics.WRENCH))
        self.stats = node.create_client(Trigger, "/mcap_recorder/stats")

    def wait_for_recorder(self) -> None:
        _spin_until(self.executor, lambda: self.wrench.get_subscription_count() >= 1
                    and self.clock.get_subscription_count() >= 2 and self.stats.service_is_ready(),
                    20.0, "the recorder's subscriptions and ~/stats")

    def publish(self, n: int) -> None:
        for _ in range(n):
            t = self.k * DT_NS
            self.clock.publish(messages.clock(t))
            self.wrench.publish(messages.wrench(t, (float(self.k), 0.0, 0.0)))
            self.k += 1
            self.executor.spin_once(timeout_sec=0.0005)

    def counts(self) -> dict:
        future = self.stats.call_async(Trigger.Request())
        _spin_until(self.executor, future.done, 20.0, "~/stats")
        return json.loads(future.result().message)


def _forces(bag):
    return [m.decoded.wrench.force.x for m in BagReader(bag).messages() if m.topic == topics.WRENCH]


def test_sigkill_leaves_the_bag_readable_up_to_the_last_chunk(launch, ros_probe, tmp_path):
    _context, node, executor = ros_probe
    bag = tmp_path / "killed"
    feed = Feed(node, executor)
    # chunks close by size only here: the wall-clock flush (0.1 s) closed the open chunk too
    # while a loaded machine answered ~/stats, and there was no open chunk left to lose
    recorder = launch.start("mcap_recorder", "-p", f"output:={bag}", *RECORD[:-2], "-p", "flush_interval_s:=60.0")
    feed.wait_for_recorder()
    feed.publish(600)
    _spin_until(executor, lambda: feed.counts()["counts"][topics.WRENCH] == 600, 20.0, "600 wrenches recorded")
    flushed = feed.counts()["flushed"][topics.WRENCH]
    assert 0 < flushed < 600, "some chunks finished, one open"
    recorder.send(signal.SIGKILL)
    recorder.popen.wait(timeout=10)
    assert recorder.popen.returncode == -signal.SIGKILL
    forces = _forces(bag)
    assert len(forces) >= flushed, (len(forces), flushed)
    assert forces == [float(k) for k in range(len(forces))], "a prefix of what was sent, in order"
    info = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    listed = {t["topic_metadata"]["name"]: t["message_count"] for t in info["topics_with_message_count"]}
    # rewritten after each finished chunk: what is on disk (the kill may fall between the two)
    assert flushed <= listed[topics.WRENCH] <= len(forces)
    fixed = tmp_path / "recovered"
    recover_bag(bag, fixed)
    with AnyReader([fixed]) as reader:
        counts = {c.topic: c.msgcount for c in reader.connections}
    assert counts[topics.WRENCH] == len(forces)


def test_sigterm_leaves_a_complete_bag(launch, ros_probe, tmp_path):
    _context, node, executor = ros_probe
    bag = tmp_path / "terminated"
    feed = Feed(node, executor)
    recorder = launch.start("mcap_recorder", "-p", f"output:={bag}", *RECORD)
    feed.wait_for_recorder()
    feed.publish(500)
    _spin_until(executor, lambda: feed.counts()["counts"][topics.WRENCH] == 500, 20.0, "500 wrenches recorded")
    recorder.send(signal.SIGTERM)
    recorder.popen.wait(timeout=120)  # a hang guard; how fast it stops is not a unit test's business
    assert recorder.popen.returncode == 0
    with open(bag / f"{bag.name}_0.mcap", "rb") as handle:
        reader = make_reader(handle)
        summary = reader.get_summary()
        assert summary is not None and summary.chunk_indexes
        assert any(m.name == "rosbag2" for m in reader.iter_metadata())
    with AnyReader([bag]) as reader:
        counts = {c.topic: c.msgcount for c in reader.connections}
        wrenches = [reader.deserialize(raw, c.msgtype).wrench.force.x
                    for c, _t, raw in reader.messages() if c.topic == topics.WRENCH]
    assert counts[topics.WRENCH] == 500 and wrenches == [float(k) for k in range(500)]
