"""foxglove_bridge: the running graph, live, in Foxglove over its WebSocket protocol.

A Foxglove WebSocket server (the foxglove-sdk package) with one channel per graph topic
(vuf_msgs_py.topics): the ``ros2msg`` schema rosbag2 would write (vuf_msgs_py.schema) and the
``cdr`` bytes as received, so Foxglove decodes them with its own ROS 2 readers, as it does our
bags. Each message goes out at its sim time (vuf_msgs_py.log_time: the same log time as in the
bag), and /clock drives the app's clock (the Time capability), so a layout made for the bags
(docs/foxglove/) shows the live loop the same way.

A topic is subscribed in ROS only while a Foxglove client subscribes to its channel (raw, best
effort: a slow viewer never holds up the loop; /robot_description transient local, to get the
latched URDF), so an idle server costs the graph nothing. `vuf run --foxglove [PORT]` starts
this node once arm_sim steps; alone: ``ros2 run vuf_bringup foxglove_bridge --ros-args -p
port:=8765`` beside any running graph.
"""
from __future__ import annotations

import threading
from dataclasses import dataclass, field
from typing import Dict, Set, Tuple

from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

from vuf_msgs_py import log_time, topics
from vuf_msgs_py.params import ParameterBinding
from vuf_msgs_py.runtime import run_node
from vuf_msgs_py.schema import ros2msg_schema
from vuf_msgs_py.topics import message_class

from vuf_controller.safety import refuse_unknown_parameters

from .foxglove_layout import DEFAULT_PORT

TIME_EVERY_NS = 20_000_000  # sim time between the app-clock updates the server broadcasts


@dataclass(frozen=True)
class BridgeParams:
    host: str = field(default="127.0.0.1", metadata={
        "unit": "", "description": "address to serve on (default 127.0.0.1: this machine only)", "read_only": True})
    port: int = field(default=DEFAULT_PORT, metadata={
        "range": (0, 65535), "unit": "", "description": "TCP port of the WebSocket server (default 8765, "
                                                          "Foxglove's; 0 = any free port)", "read_only": True})
    topics: Tuple[str, ...] = field(default=tuple(topics.TOPICS), metadata={
        "unit": "", "description": "graph topics to offer (default: all)", "read_only": True})


PARAMETER_GROUPS = (("", "", BridgeParams()),)


def subscription_qos(name: str) -> QoSProfile:
    spec = topics.topic(name)
    if spec.qos.durability == "transient_local":
        return QoSProfile(depth=spec.qos.depth, reliability=ReliabilityPolicy.RELIABLE,
                          durability=DurabilityPolicy.TRANSIENT_LOCAL)
    return QoSProfile(depth=10, reliability=ReliabilityPolicy.BEST_EFFORT, durability=DurabilityPolicy.VOLATILE)


class _Listener:
    """foxglove-sdk calls these from its own thread: only record what clients want."""

    def __init__(self) -> None:
        self.lock = threading.Lock()
        self.wanted: Dict[str, Set[int]] = {}  # topic -> ids of subscribed clients

    def on_subscribe(self, client, channel) -> None:
        with self.lock:
            self.wanted.setdefault(channel.topic, set()).add(client.id)

    def on_unsubscribe(self, client, channel) -> None:
        with self.lock:
            self.wanted.get(channel.topic, set()).discard(client.id)

    def topics(self) -> Set[str]:
        with self.lock:
            return {t for t, clients in self.wanted.items() if clients}


class FoxgloveBridgeNode(Node):
    def __init__(self) -> None:
        import foxglove

        super().__init__("foxglove_bridge", parameter_overrides=[Parameter("use_sim_time", value=True)])
        self.params = ParameterBinding(self, (("", BridgeParams()),))
        p = self.params[""]
        unknown = [t for t in p.topics if t not in topics.TOPICS]
        if unknown:
            raise ValueError(f"foxglove_bridge: unknown topics {unknown}; graph topics are {sorted(topics.TOPICS)}")
        self.listener = _Listener()
        self.context_fg = foxglove.Context()
        self.channels = {}
        for name in p.topics:
            type_name = topics.topic(name).type
            schema = foxglove.Schema(name=type_name, encoding="ros2msg", data=ros2msg_schema(type_name).encode())
            self.channels[name] = foxglove.Channel(name, schema=schema, message_encoding="cdr",
                                                   context=self.context_fg)
        try:
            self.server = foxglove.start_server(name="vuf-force", host=p.host, port=p.port,
                                                capabilities=[foxglove.Capability.Time],
                                                server_listener=self.listener, context=self.context_fg)
        except Exception as exc:  # the SDK raises its own error for a port in use
            raise ValueError(f"foxglove_bridge: cannot serve on {p.host}:{p.port}: {exc}") from None
        self.subscriptions_by_topic: Dict[str, object] = {}
        self.create_timer(0.05, self._follow_clients, clock=Clock(clock_type=ClockType.STEADY_TIME))
        refuse_unknown_parameters(self)
        # the line `vuf run --foxglove` and the tests wait for
        self.get_logger().info(f"serving {len(self.channels)} topics at ws://{p.host}:{self.server.port}")

    def _follow_clients(self) -> None:
        """Subscribe in ROS to what clients subscribe to in Foxglove, and drop the rest."""
        wanted = self.listener.topics() & set(self.channels)
        if topics.CLOCK_TOPIC in self.channels:
            wanted.add(topics.CLOCK_TOPIC)  # drives the app's clock even when no panel shows it
        for name in wanted - set(self.subscriptions_by_topic):
            self.subscriptions_by_topic[name] = self.create_subscription(
                message_class(topics.topic(name).type), name, self._forward(name), subscription_qos(name), raw=True)
        for name in set(self.subscriptions_by_topic) - wanted:
            self.destroy_subscription(self.subscriptions_by_topic.pop(name))

    def _forward(self, name: str):
        channel = self.channels[name]
        stamp_of = log_time.reader(name)
        clock = self.get_clock()
        is_clock = name == topics.CLOCK_TOPIC
        last_time = [None]

        def forward(data: bytes) -> None:
            t_ns = stamp_of(data)
            if t_ns is None:
                t_ns = clock.now().nanoseconds
            channel.log(data, log_time=t_ns)
            # the app's clock: every TIME_EVERY_NS of sim time is plenty (500 ticks a second
            # would be as many frames to every client)
            if is_clock and (last_time[0] is None or not 0 <= t_ns - last_time[0] < TIME_EVERY_NS):
                self.server.broadcast_time(t_ns)
                last_time[0] = t_ns
        return forward

    def close(self) -> None:
        server = getattr(self, "server", None)
        if server is not None:
            server.stop()
            self.server = None


def main(args=None) -> int:
    return run_node(FoxgloveBridgeNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
