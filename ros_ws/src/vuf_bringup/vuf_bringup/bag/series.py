"""Our topics of a bag as numpy series (`load_series`), each topic on its own time axis.

A topic whose messages all have one layout (the same length, frame_id, joint names, state
labels: every bag our graph or the core backend records) is read in one numpy pass
(`vuf_msgs_py.cdr_batch.BatchEncoder.decode`, the inverse of the core backend's encoder); any
other topic message by message with `vuf_msgs_py.cdr`'s readers, or mcap_ros2 for bytes those do
not read. Both give the same floats bit for bit (tests/vuf_msgs_py/test_cdr_batch.py,
tests/vuf_bringup/test_bag_roundtrip.py). A 25 s run's 112,500 series messages: ~0.8 s one by one,
~0.05 s batched.
"""
from __future__ import annotations

from typing import Any, Dict, List, Optional, Tuple, Union

import numpy as np
from mcap.records import Channel, Message, Schema

from vuf_msgs_py import cdr, cdr_batch, state_layout
from vuf_msgs_py.cdr import NS_PER_S
from vuf_msgs_py.topics import (
    CONTACT_WRENCH, EE_POSE, IMPEDANCE_STATE, JOINT_STATES, OFFSET, REFERENCE_POSE, SURFACE, TORQUE_CMD, WRENCH,
)

from .reader import BagReader, PathLike, Raw, _Decoders

_POSITION_TOPICS = {EE_POSE: "ee", REFERENCE_POSE: "reference"}
_SERIES_TOPICS = (WRENCH, CONTACT_WRENCH, EE_POSE, SURFACE, OFFSET, IMPEDANCE_STATE, REFERENCE_POSE, JOINT_STATES, TORQUE_CMD)
RESERVED_KEYS = frozenset({
    "t", "force", "contact_t", "force_true", "ee_t", "ee_x", "ee_y", "ee_z", "surface_t", "x_e", "offset_t", "offset_x", "offset_y",
    "offset_z", "state_t", "reference_t", "reference_x", "reference_y", "reference_z", "joint_t",
    "joint_names", "joint_position", "joint_velocity", "joint_effort", "torque_t", "torque_cmd",
})
_MATRICES = ("joint_position", "joint_velocity", "joint_effort", "torque_cmd")

_GROUPS = {
    "t": ("force",), "contact_t": ("force_true",), "ee_t": ("ee_x", "ee_y", "ee_z"), "surface_t": ("x_e",),
    "offset_t": ("offset_x", "offset_y", "offset_z"), "state_t": (),
    "reference_t": ("reference_x", "reference_y", "reference_z"),
    "joint_t": ("joint_position", "joint_velocity", "joint_effort"), "torque_t": ("torque_cmd",),
}


def _stamp_s(decoded: Any, message: Message) -> float:
    """Header stamp in s; messages without a header use the record's publish time (its stamp)."""
    header = getattr(decoded, "header", None)
    if header is not None:
        return header.stamp.sec + header.stamp.nanosec * 1e-9
    return message.publish_time * 1e-9


def _seconds(t_ns):
    """A header stamp in s computed as `_stamp_s` does (sec + nanosec * 1e-9: the same float);
    an int, or an int64 array (numpy's // and % floor as Python's)."""
    return t_ns // NS_PER_S + (t_ns % NS_PER_S) * 1e-9


# The series' fields straight from the CDR bytes (vuf_msgs_py.cdr: any valid CDR of the type,
# either byte order, tested against rclpy and rosbags): ~1 µs a message, where mcap_ros2's
# generic decoder builds a message object in Python (~50 µs; 7-10 s for a 25 s run's bag).
def _fast_stamped(doubles: int, type_name: str):
    def read(data: bytes, _message: Message):
        t_ns, _frame, values = cdr.read_stamped(data, type_name, doubles)
        return _seconds(t_ns), values
    return read


def _fast_joint_state(data: bytes, _message: Message):
    sample = cdr.read_joint_state(data)
    return _seconds(sample.t_ns), (sample.name, sample.position, sample.velocity, sample.effort)


def _fast_state(data: bytes, message: Message):
    labels, values = cdr.read_float64_multi_array(data)
    if not labels:
        raise ValueError("Float64MultiArray has no layout dimension: not a labelled impedance state")
    return message.publish_time * 1e-9, state_layout.unpack(labels, list(values))


_STAMPED = {"geometry_msgs/msg/WrenchStamped": (6, cdr_batch.wrench_stamped),
            "geometry_msgs/msg/PoseStamped": (7, cdr_batch.pose_stamped),
            "geometry_msgs/msg/PointStamped": (3, cdr_batch.point_stamped),
            "geometry_msgs/msg/Vector3Stamped": (3, cdr_batch.vector3_stamped)}
_FAST = {name: _fast_stamped(doubles, name) for name, (doubles, _) in _STAMPED.items()}
_FAST.update({"sensor_msgs/msg/JointState": _fast_joint_state, "std_msgs/msg/Float64MultiArray": _fast_state})


def _slow_fields(msg: Any, message: Message):
    """(stamp s, fields) of a message object decoded by mcap_ros2, as the `_FAST` readers give them."""
    t = _stamp_s(msg, message)
    if hasattr(msg, "wrench"):
        f, q = msg.wrench.force, msg.wrench.torque
        return t, (f.x, f.y, f.z, q.x, q.y, q.z)
    if hasattr(msg, "pose"):
        p, o = msg.pose.position, msg.pose.orientation
        return t, (p.x, p.y, p.z, o.x, o.y, o.z, o.w)
    if hasattr(msg, "point") or hasattr(msg, "vector"):
        v = msg.point if hasattr(msg, "point") else msg.vector
        return t, (v.x, v.y, v.z)
    if hasattr(msg, "effort"):
        return t, (list(msg.name), list(msg.position), list(msg.velocity), list(msg.effort))
    return t, state_layout.from_message(msg)


def _fields(decoders: _Decoders, schema: Optional[Schema], channel: Channel, message: Message):
    """(stamp s, fields) of one series message: from the bytes when the type is one `cdr` reads,
    else (or when those bytes do not read) through mcap_ros2, whose error then names the problem."""
    fast = _FAST.get(schema.name) if schema is not None and channel.message_encoding == "cdr" else None
    if fast is not None:
        try:
            return fast(message.data, message)
        except ValueError:
            pass
    msg = decoders.decode(schema, channel, message.data)
    if msg is None:
        raise ValueError(f"cannot decode {channel.topic} ({schema.name if schema else 'no schema'})")
    return _slow_fields(msg, message)


# -- one topic at once -------------------------------------------------------------------------

def _layout(type_name: str, first: bytes) -> Tuple[cdr_batch.BatchEncoder, Any]:
    """The batch layout of a topic's first message and what the layout says beyond the floats
    (joint names and sequence lengths; state labels); ValueError when there is none."""
    if type_name in _STAMPED:
        doubles, make = _STAMPED[type_name]
        return make(cdr.read_stamped(first, type_name, doubles).frame_id), None
    if type_name == "sensor_msgs/msg/JointState":
        s = cdr.read_joint_state(first)
        counts = (len(s.position), len(s.velocity), len(s.effort))
        return cdr_batch.joint_state(s.name, counts, s.frame_id), (s.name, counts)
    if type_name == "std_msgs/msg/Float64MultiArray":
        labels, values = cdr.read_float64_multi_array(first)
        if len(labels) != len(values):  # not one dimension per value: read one by one
            raise ValueError("not the one-label-per-value layout")
        return cdr_batch.float64_multi_array(state_layout.dimensions(labels), len(values)), labels
    raise ValueError(f"no batch layout for {type_name}")


def _batched(raws: List[Raw]) -> Optional[Tuple[np.ndarray, np.ndarray, Any]]:
    """(stamps s or publish times s, values (n, width), layout extras) of a topic whose messages
    all have its first message's layout; None otherwise (then read one by one)."""
    schema, channel, first = raws[0]
    if schema is None or channel.message_encoding != "cdr":
        return None
    try:
        encoder, extras = _layout(schema.name, first.data)
        t_ns, values = encoder.decode(b"".join(message.data for _s, _c, message in raws))
    except ValueError:
        return None
    if t_ns is None:
        t = np.array([message.publish_time for _s, _c, message in raws], dtype=np.float64) * 1e-9
    else:
        t = _seconds(t_ns)
    return t, values, extras


def _one_by_one(decoders: _Decoders, topic: str, raws: List[Raw], cols: Dict[str, List[Any]],
                state: Dict[str, List[float]], joint_names: List[str]) -> None:
    for schema, channel, message in raws:
        t, fields = _fields(decoders, schema, channel, message)
        if topic == IMPEDANCE_STATE:
            values = fields
            # The array has no header: its "t" label carries the sim time it answers.
            t = values.pop("t", t)
            _check_labels(values)
            for name in values:
                if name not in state:  # a label new in this bag: NaN for the samples before it
                    state[name] = [float("nan")] * len(cols["state_t"])
            for name, column in state.items():
                column.append(values.get(name, float("nan")))
            cols["state_t"].append(t)
        elif topic in (JOINT_STATES, TORQUE_CMD):
            names, position, velocity, effort = fields
            if topic == TORQUE_CMD:
                cols["torque_t"].append(t)
                cols["torque_cmd"].append(list(effort))
                continue
            if not joint_names:
                joint_names.extend(names)
            cols["joint_t"].append(t)
            for key, row in zip(_MATRICES, (position, velocity, effort)):
                cols[key].append(list(row))
        else:
            time_key, members = _COLUMNS[topic]
            cols[time_key].append(t)
            for key, value in zip(members, fields):
                cols[key].append(value)


_COLUMNS = {WRENCH: ("t", ("force",)), CONTACT_WRENCH: ("contact_t", ("force_true",)),
            SURFACE: ("surface_t", ("x_e",)), OFFSET: ("offset_t", ("offset_x", "offset_y", "offset_z")),
            **{topic: (f"{p}_t", (f"{p}_x", f"{p}_y", f"{p}_z")) for topic, p in _POSITION_TOPICS.items()}}


def _check_labels(values) -> None:
    clash = RESERVED_KEYS.intersection(values)
    if clash:
        raise ValueError(f"/impedance/state labels {sorted(clash)} collide with series keys")


def _from_batch(topic: str, t: np.ndarray, values: np.ndarray, extras: Any, series: Dict[str, np.ndarray],
                state: Dict[str, np.ndarray], joint_names: List[str]) -> None:
    if topic == IMPEDANCE_STATE:
        column = dict(zip(state_layout.labels_of(list(extras), values.shape[1]), range(values.shape[1])))
        if "t" in column:
            t = values[:, column.pop("t")].copy()
        _check_labels(column)
        series["state_t"] = t
        state.update({name: values[:, i].copy() for name, i in column.items()})
    elif topic in (JOINT_STATES, TORQUE_CMD):
        names, (a, b, c) = extras
        if topic == TORQUE_CMD:
            series["torque_t"], series["torque_cmd"] = t, values[:, a + b:].copy()
            return
        joint_names.extend(names)
        series["joint_t"] = t
        for key, part in zip(_MATRICES, (values[:, :a], values[:, a:a + b], values[:, a + b:])):
            series[key] = part.copy()
    else:
        time_key, members = _COLUMNS[topic]
        series[time_key] = t
        for i, key in enumerate(members):
            series[key] = values[:, i].copy()


def _matrix(rows: List[List[float]]) -> np.ndarray:
    width = max((len(r) for r in rows), default=0)
    if any(len(r) != width for r in rows):
        raise ValueError(f"joint arrays change length within the bag: {sorted({len(r) for r in rows})}")
    return np.asarray(rows, dtype=float).reshape(len(rows), width)


def load_series(bag: Union[PathLike, BagReader]) -> Dict[str, np.ndarray]:
    """Numpy arrays of our topics, each topic with its own time axis (header stamp, s).

    Keys: t, force (measured: /ft_sensor/wrench force.x); contact_t, force_true (the true
    contact force: /contact/wrench force.x; empty in bags from before issue 18); ee_t, ee_x/y/z; surface_t, x_e; offset_t, offset_x/y/z;
    state_t (the state's "t" label, else its recorded stamp) and one array per other
    /impedance/state label (d, k, alpha, f_r, ...); reference_t,
    reference_x/y/z; joint_t, joint_names, joint_position/velocity/effort (N×n); torque_t,
    torque_cmd (N×n). A topic missing from the bag gives empty arrays.
    """
    reader = bag if isinstance(bag, BagReader) else BagReader(bag)
    by_topic: Dict[str, List[Raw]] = {}
    # File order skips the log-time merge; each topic is sorted by its stamps below.
    for raw in reader.raw_messages(_SERIES_TOPICS, ordered=False):
        by_topic.setdefault(raw[1].topic, []).append(raw)
    cols: Dict[str, List[Any]] = {key: [] for key in RESERVED_KEYS if key != "joint_names"}
    series: Dict[str, np.ndarray] = {}
    state_lists: Dict[str, List[float]] = {}
    state: Dict[str, np.ndarray] = {}
    joint_names: List[str] = []
    decoders = _Decoders()
    for topic, raws in by_topic.items():
        batch = _batched(raws)
        if batch is None:
            _one_by_one(decoders, topic, raws, cols, state_lists, joint_names)
        else:
            _from_batch(topic, *batch, series, state, joint_names)
    for key, values in cols.items():
        if key not in series:
            series[key] = _matrix(values) if key in _MATRICES else np.asarray(values, dtype=float)
    state.update({name: np.asarray(values, dtype=float) for name, values in state_lists.items()})
    series.update(state)
    for time_key, members in _GROUPS.items():
        members = members + (tuple(state) if time_key == "state_t" else ())
        order = np.argsort(series[time_key], kind="stable")
        for key in (time_key,) + members:
            series[key] = series[key][order]
    series["joint_names"] = np.asarray(joint_names, dtype=str)
    return series
