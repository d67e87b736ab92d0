"""rclpy QoS profiles from the rclpy-free specs in `vuf_msgs_py.topics`."""
from __future__ import annotations

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from .topics import QoSSpec, topic

_RELIABILITY = {"reliable": ReliabilityPolicy.RELIABLE, "best_effort": ReliabilityPolicy.BEST_EFFORT}
_DURABILITY = {"volatile": DurabilityPolicy.VOLATILE, "transient_local": DurabilityPolicy.TRANSIENT_LOCAL}
_HISTORY = {"keep_last": HistoryPolicy.KEEP_LAST, "keep_all": HistoryPolicy.KEEP_ALL}


def to_rclpy(spec: QoSSpec) -> QoSProfile:
    return QoSProfile(
        depth=spec.depth,
        reliability=_RELIABILITY[spec.reliability],
        durability=_DURABILITY[spec.durability],
        history=_HISTORY[spec.history],
    )


def qos_for(topic_name: str) -> QoSProfile:
    """The QoS profile every publisher and subscriber of `topic_name` uses."""
    return to_rclpy(topic(topic_name).qos)
