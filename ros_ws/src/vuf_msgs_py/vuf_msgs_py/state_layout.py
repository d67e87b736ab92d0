"""The labelled layout of /impedance/state (std_msgs/Float64MultiArray).

The array carries one value per label, in this order; ``layout.dim[0].label`` holds the labels
joined by commas so that a bag is self-describing (PlotJuggler and pandas users see names).
"""
from __future__ import annotations

from typing import Dict, Mapping, Sequence, Tuple

IMPEDANCE_STATE_LABELS: Tuple[str, ...] = (
    "t",  # sim time (s) of the wrench sample this state answers: the array has no header
    "d", "k", "delta_d", "delta_k", "alpha", "beta1", "beta2", "k_a", "y_m", "e", "ec",
    "delta_x", "delta_xd", "f", "f_r", "f_dot", "u", "s", "k_sw", "strategy_id",
    "guard_violations", "guard_active", "input_ok", "stale", "fault", "dropped",
)
STRATEGY_IDS: Dict[str, int] = {"constant": 0, "vuf_mraic": 1, "ftsmc": 2}


def pack(values: Mapping[str, float], labels: Sequence[str] = IMPEDANCE_STATE_LABELS) -> Tuple[str, list]:
    """Values in label order plus the label string; KeyError names missing labels."""
    missing = [name for name in labels if name not in values]
    if missing:
        raise KeyError(f"impedance state is missing {missing}")
    return ",".join(labels), [float(values[name]) for name in labels]


def unpack(label: str, data: Sequence[float]) -> Dict[str, float]:
    """Inverse of `pack`: a dict from the label string and the data array."""
    labels = label.split(",") if label else []
    if len(labels) != len(data):
        raise ValueError(f"layout has {len(labels)} labels but data has {len(data)} values")
    return dict(zip(labels, (float(v) for v in data)))


def to_message(values: Mapping[str, float]):
    """A std_msgs/Float64MultiArray carrying `values` in the labelled layout."""
    from std_msgs.msg import Float64MultiArray, MultiArrayDimension

    label, data = pack(values)
    msg = Float64MultiArray()
    msg.layout.dim = [MultiArrayDimension(label=label, size=len(data), stride=len(data))]
    msg.data = data
    return msg


def from_message(msg) -> Dict[str, float]:
    """Labelled dict from a Float64MultiArray (rclpy or rosbags message object)."""
    if not msg.layout.dim:
        raise ValueError("Float64MultiArray has no layout dimension: not a labelled impedance state")
    return unpack(msg.layout.dim[0].label, list(msg.data))
