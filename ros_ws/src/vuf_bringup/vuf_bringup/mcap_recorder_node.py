"""mcap_recorder: records every graph topic, serialized as received, into a rosbag2 bag.

Raw subscriptions (no deserialisation) with QoS that match each topic's publishers; the bag is
a rosbag2 directory (metadata.yaml + one chunked, indexed MCAP file) written by
`vuf_bringup.bag.BagWriter`, flushed chunk by chunk so a crash loses at most the open chunk.
Log times are sim time, the message's own (`vuf_msgs_py.log_time`: the header stamp, the
clock, the labelled state's t), so the bag equals the core backend's including log times;
unstamped messages get the recorder's sim clock (use_sim_time, as `ros2 bag record
--use-sim-time`).
`~/stats` (std_srvs/Trigger) answers with the per-topic counts as JSON.

Crash safety: chunks close by size and every `flush_interval_s` of sim time, and a wall-clock
timer closes an open chunk that has waited `flush_interval_s` of wall time (a stalled clock
must not keep messages off the disk). SIGKILL loses at most the open chunk (the bag reads up
to the last finished one; `vuf bag recover` indexes it); SIGINT and SIGTERM close the bag
completely (summary, indexes, final metadata.yaml).
"""
from __future__ import annotations

import dataclasses
import json
import signal
import sys
from dataclasses import dataclass, field
from typing import Tuple

from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.parameter import Parameter
from std_srvs.srv import Trigger

from vuf_msgs_py import log_time, topics
from vuf_msgs_py.params import ParameterBinding
from vuf_msgs_py.qos import to_rclpy
from vuf_msgs_py.runtime import SchedulingParams, configure_scheduling, run_node
from vuf_msgs_py.topics import message_class

from vuf_controller.safety import refuse_unknown_parameters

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


PARAMETER_GROUPS = (("", RecorderParams(output="<bag directory>")), ("sched", "", SchedulingParams()))


def _recording_qos(spec: topics.QoSSpec):
    # Deep queue whatever the publisher keeps: the recorder must never drop what reached it.
    return to_rclpy(dataclasses.replace(spec, depth=max(spec.depth, 1000)))


class McapRecorderNode(Node):
    def __init__(self) -> None:
        super().__init__("mcap_recorder", parameter_overrides=[Parameter("use_sim_time", value=True)])
        # Parameters
        self.params = ParameterBinding(self, (("", RecorderParams(output="")), ("sched", "", SchedulingParams())))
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
        # Timers (wall clock: bounds what a crash loses while the sim clock stands still)
        self._flushed_seen = 0
        if p.flush_interval_s > 0.0:
            self.create_timer(p.flush_interval_s, self._on_flush_timer, clock=Clock(clock_type=ClockType.STEADY_TIME))
        refuse_unknown_parameters(self)
        # SIGINT/SIGTERM end the spin loop between callbacks (run_node closes the bag then):
        # rclpy's handlers would raise KeyboardInterrupt inside a callback, between the MCAP
        # write and the count, and the final metadata.yaml would miss that message.
        for sig in (signal.SIGINT, signal.SIGTERM):
            signal.signal(sig, self._on_stop_signal)
        self.get_logger().info(f"recording {len(p.topics)} topics to {p.output}")
        # Scheduling last: threads started during set-up stay on the normal scheduler
        configure_scheduling(self.params["sched"].realtime_priority, self.get_logger().warning)

    def _on_stop_signal(self, _signum, _frame) -> None:
        self.finished = True

    def _callback(self, name: str):
        clock = self.get_clock()
        stamp_of = log_time.reader(name)

        def record(data: bytes) -> None:
            t_ns = stamp_of(data)
            self.writer.write(name, data, clock.now().nanoseconds if t_ns is None else t_ns)
        return record

    def _on_flush_timer(self) -> None:
        """Close the open chunk if no chunk closed since the last tick."""
        flushed = sum(self.writer.flushed_counts.values())
        if flushed == self._flushed_seen and not self.writer.closed and self.writer.message_count > flushed:
            self.writer.flush()
        self._flushed_seen = sum(self.writer.flushed_counts.values())

    def _on_stats(self, _request, response):
        response.success = True
        response.message = json.dumps({"counts": self.writer.counts, "flushed": self.writer.flushed_counts})
        return response

    def close(self) -> None:
        if not self.writer.closed:
            self.writer.close()
            # print, not the logger: after SIGINT/SIGTERM the context (and /rosout) is gone
            print(f"[mcap_recorder] bag closed: {sum(self.writer.counts.values())} messages", file=sys.stderr)


def main(args=None) -> int:
    return run_node(McapRecorderNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
