"""The labelled layout of /impedance/state (std_msgs/Float64MultiArray).

The array carries one value per label, in this order, and ``layout.dim[i].label`` names
``data[i]``: one MultiArrayDimension per label, so a bag is self-describing and a user of
Foxglove's Raw Messages panel, PlotJuggler or pandas reads the name beside its index (a
single comma-joined label, as before issue 16, made them count commas to find that f_r is
``data[15]``). The geometry stays a valid MultiArrayLayout of the same N values:
dim[0] has size = stride = N, every other dimension size = stride = 1 (shape (N, 1, ..., 1)).
`unpack`/`from_message` also read the old one-label form, so older bags still load.

The array has no header: its first value, ``t``, is the sim time (s) of the wrench sample
the state answers; the recorder logs the message at that time (`stamp_ns`).
"""
from __future__ import annotations

import math
from typing import Dict, Mapping, Optional, Sequence, Tuple, Union

#: F/T zeroing and tool gravity compensation (vuf_controller.ft_compensation), base axes:
#: f = f_measured - ft_bias_fx - ft_weight_fx; what was removed from this sample's reading
FT_STATE_LABELS: Tuple[str, ...] = (
    "f_measured", *(f"ft_bias_{a}" for a in ("fx", "fy", "fz", "tx", "ty", "tz")),
    *(f"ft_weight_{a}" for a in ("fx", "fy", "fz", "tx", "ty", "tz")), "ft_zeroing", "ft_zeroings",
)
IMPEDANCE_STATE_LABELS: Tuple[str, ...] = (
    "t",  # sim time (s) of the wrench sample this state answers: the array has no header
    "d", "k", "delta_d", "delta_k", "alpha", "beta1", "beta2", "k_a", "y_m", "e", "ec",
    "delta_x", "delta_xd", "f", "f_r", "f_dot", "u", "s", "k_sw", "strategy_id",
    "guard_violations", "guard_active", "input_ok", "stale", "fault", "dropped",
    *FT_STATE_LABELS,
)
STRATEGY_IDS: Dict[str, int] = {"constant": 0, "vuf_mraic": 1, "ftsmc": 2}


Dimension = Tuple[str, int, int]  # MultiArrayDimension (label, size, stride)


def dimensions(labels: Sequence[str] = IMPEDANCE_STATE_LABELS) -> Tuple[Dimension, ...]:
    """One dimension per label: the first with size = stride = len(labels), the rest 1, 1."""
    n = len(labels)
    return tuple((name, n, n) if i == 0 else (name, 1, 1) for i, name in enumerate(labels))


def pack(values: Mapping[str, float], labels: Sequence[str] = IMPEDANCE_STATE_LABELS
         ) -> Tuple[Tuple[Dimension, ...], list]:
    """The layout dimensions and the values in label order; KeyError names missing labels."""
    missing = [name for name in labels if name not in values]
    if missing:
        raise KeyError(f"impedance state is missing {missing}")
    return dimensions(labels), [float(values[name]) for name in labels]


def labels_of(dim_labels: Sequence[str], n: int) -> Sequence[str]:
    """The value labels of a layout: one per dimension, or the pre-issue-16 single
    comma-joined label."""
    if len(dim_labels) == 1 and n != 1:
        return dim_labels[0].split(",") if dim_labels[0] else []
    return dim_labels


def unpack(labels: Union[str, Sequence[str]], data: Sequence[float]) -> Dict[str, float]:
    """Inverse of `pack`: a dict from the dimension labels (or one comma-joined label) and data."""
    names = labels_of([labels] if isinstance(labels, str) else list(labels), len(data))
    if len(names) != len(data):
        raise ValueError(f"layout has {len(names)} labels but data has {len(data)} values")
    return dict(zip(names, (float(v) for v in data)))


def to_message(values: Mapping[str, float]):
    """A std_msgs/Float64MultiArray carrying `values` in the labelled layout."""
    from std_msgs.msg import Float64MultiArray, MultiArrayDimension

    dims, data = pack(values)
    msg = Float64MultiArray()
    msg.layout.dim = [MultiArrayDimension(label=label, size=size, stride=stride) for label, size, stride in dims]
    msg.data = data
    return msg


def from_message(msg) -> Dict[str, float]:
    """Labelled dict from a Float64MultiArray (rclpy or rosbags message object)."""
    if not msg.layout.dim:
        raise ValueError("Float64MultiArray has no layout dimension: not a labelled impedance state")
    return unpack([d.label for d in msg.layout.dim], list(msg.data))


def from_cdr(data: bytes) -> Dict[str, float]:
    """`from_message` of the CDR bytes of a Float64MultiArray (a raw subscription, a bag record):
    the nodes' own decoder, without building rclpy's 60 MultiArrayDimension objects."""
    from .cdr import read_float64_multi_array

    return unpack(*read_float64_multi_array(data))


def stamp_ns(data: bytes) -> Optional[int]:
    """The sim time (ns) of the CDR bytes of an /impedance/state message: its ``t`` value;
    None when the bytes do not hold a labelled state that starts with ``t``."""
    from .cdr import read_float64_multi_array

    try:
        labels, values = read_float64_multi_array(data)
    except ValueError:
        return None
    names = labels_of(labels, len(values))
    if not values or len(names) != len(values) or names[0] != "t" or not math.isfinite(values[0]):
        return None
    return int(round(values[0] * 1e9))
