"""mcap_recorder: records every graph topic, serialized as received, into a rosbag2 bag.

Raw subscriptions (no deserialisation) with QoS that match each topic's publishers; the bag is
a rosbag2 directory (metadata.yaml + one chunked, indexed MCAP file) written by
`vuf_bringup.bag.BagWriter`, flushed chunk by chunk so a crash loses at most the open chunk.
Log times are sim time (the node runs with use_sim_time, as `ros2 bag record --use-sim-time`).
`~/stats` (std_srvs/Trigger) answers with the per-topic counts as JSON.
"""
from __future__ import annotations

import dataclasses
import json
from dataclasses import dataclass, field
from typing import Tuple

from rclpy.node import Node
from rclpy.parameter import Parameter
from std_srvs.srv import Trigger

from vuf_msgs_py import topics
from vuf_msgs_py.params import ParameterBinding
from vuf_msgs_py.qos import to_rclpy
from vuf_msgs_py.runtime import run_node
from vuf_msgs_py.topics import message_class

from .bag.writer import BagWriter, WriterOptions


@dataclass(frozen=True)
class RecorderParams:
    output: str = field(default="", metadata={
        "unit": "", "description": "bag directory to create (must not exist or be empty)", "read_only": True})
    topics: Tuple[str, ...] = field(default=tuple(topics.TOPICS), metadata={
        "unit": "", "description": "topics to record (default: every graph topic)", "read_only": True})
    chunk_size: int = field(default=1 << 20, metadata={
        "range": (1024, 1 << 30), "unit": "B", "description": "MCAP chunk size", "read_only": True})
    flush_interval_s: float = field(default=1.0, metadata={
        "range": (0.0, 3600.0), "unit": "s",
        "description": "close a chunk at least this often (sim time); bounds what a crash loses", "read_only": True})

    def validate(self) -> None:
        if not self.output:
            raise ValueError("mcap_recorder: parameter 'output' (bag directory) is required")
        unknown = [t for t in self.topics if t not in topics.TOPICS]
        if unknown:
            raise ValueError(f"mcap_recorder: unknown topics {unknown}; graph topics are {sorted(topics.TOPICS)}")


PARAMETER_GROUPS = (("", RecorderParams(output="<bag directory>")),)


def _recording_qos(spec: topics.QoSSpec):
    # Deep queue whatever the publisher keeps: the recorder must never drop what reached it.
    return to_rclpy(dataclasses.replace(spec, depth=max(spec.depth, 1000)))


class McapRecorderNode(Node):
    def __init__(self) -> None:
        super().__init__("mcap_recorder", parameter_overrides=[Parameter("use_sim_time", value=True)])
        # Parameters
        self.params = ParameterBinding(self, (("", RecorderParams(output="")),))
        p = self.params[""]
        p.validate()
        self.writer = BagWriter(p.output, WriterOptions(chunk_size=p.chunk_size, flush_interval_s=p.flush_interval_s))
        # Subscriptions
        for name in p.topics:
            spec = topics.topic(name)
            self.writer.add_topic(name, spec.type, spec.qos)
            self.create_subscription(message_class(spec.type), name, self._callback(name),
                                     _recording_qos(spec.qos), raw=True)
        # Services
        self.create_service(Trigger, "~/stats", self._on_stats)
        self.get_logger().info(f"recording {len(p.topics)} topics to {p.output}")

    def _callback(self, name: str):
        clock = self.get_clock()

        def record(data: bytes) -> None:
            self.writer.write(name, data, clock.now().nanoseconds)
        return record

    def _on_stats(self, _request, response):
        response.success = True
        response.message = json.dumps({"counts": self.writer.counts, "flushed": self.writer.flushed_counts})
        return response

    def close(self) -> None:
        if not self.writer.closed:
            self.writer.close()
            self.get_logger().info(f"bag closed: {sum(self.writer.counts.values())} messages")


def main(args=None) -> int:
    return run_node(McapRecorderNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
