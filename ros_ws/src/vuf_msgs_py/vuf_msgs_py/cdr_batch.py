"""Many messages of one type in one numpy pass: the same CDR bytes as `vuf_msgs_py.cdr`.

The core backend records ten messages a step; packing each with its own `struct.pack`, and
reading back the ones the stages take, cost ~90 µs a step in Python. Here a batch of `n`
messages of one type whose constant part (frame_id, joint names, sequence lengths, layout
labels) does not change is one `(n, length)` byte array: every row starts as a copy of a
template message made by the per-message encoder, and only the stamp and the float64 fields
are written, column by column, through a structured view. The layout (where each field
sits, its alignment and padding) is the one `cdr.Layout` computed for the per-message
encoder, so there is one description of each message; tests/vuf_msgs_py/test_cdr.py checks
the batches byte for byte against `cdr` and rclpy's serializer.
"""
from __future__ import annotations

from typing import List, Optional, Sequence, Tuple

import numpy as np

from . import cdr
from .topics import BASE_FRAME

_INT32 = (-(1 << 31), (1 << 31) - 1)


class BatchEncoder:
    """`encode(values, t_ns)`: n messages of `type_name`, back to back, `length` bytes each.

    `values` is (n, width) float64: the message's float64 fields in message order (a
    WrenchStamped: fx fy fz tx ty tz); `t_ns` the n header stamps (None for a type without one).
    """

    def __init__(self, type_name: str, template: bytes, layout: cdr.Layout, stamped: bool) -> None:
        self.type_name, self.length, self.stamped = type_name, len(template), stamped
        fields = layout.fields
        names, formats, offsets = [], [], []
        if stamped:
            if tuple(fields[:2]) != (cdr.Field(4, "i", 1), cdr.Field(8, "I", 1)):
                raise ValueError(f"{type_name}: a stamped layout starts with sec, nanosec; got {fields[:2]}")
            names += ["sec", "nsec"]
            formats += ["<i4", "<u4"]
            offsets += [4, 8]
        self._columns: List[Tuple[str, slice]] = []
        width = 0
        for i, f in enumerate(f for f in fields if f.code == "d"):  # everything else is constant
            name = f"d{i}"
            names.append(name)
            formats.append("<f8" if f.count == 1 else ("<f8", (f.count,)))
            offsets.append(f.offset)
            self._columns.append((name, slice(width, width + f.count) if f.count > 1 else width))
            width += f.count
        self.width = width
        self._dtype = np.dtype({"names": names, "formats": formats, "offsets": offsets,
                                "itemsize": self.length})
        self._template = np.frombuffer(template, np.uint8)
        # what decode checks: the bytes no stamp or float64 field covers, less the encapsulation
        # options and the alignment gaps (rclpy's serializer leaves whatever was in memory there)
        self._constant = np.ones(self.length, bool)
        self._constant[2:4] = False
        for name in names:
            start = self._dtype.fields[name][1]
            self._constant[start:start + self._dtype.fields[name][0].itemsize] = False
        for start, length in layout.pads:
            self._constant[start:start + length] = False

    def encode(self, values: np.ndarray, t_ns: Optional[np.ndarray] = None) -> bytes:
        values = np.asarray(values)
        if values.dtype != np.float64 or values.ndim != 2 or values.shape[1] != self.width:
            raise ValueError(f"{self.type_name}: values must be float64 of shape (n, {self.width}), "
                             f"got {values.dtype} {values.shape}")
        n = values.shape[0]
        raw = np.empty((n, self.length), np.uint8)
        raw[:] = self._template  # constant part and zero padding, as the per-message encoder wrote them
        rec = raw.view(self._dtype).reshape(n)
        if self.stamped:
            if t_ns is None or len(t_ns) != n:
                raise ValueError(f"{self.type_name}: {n} messages need {n} stamps")
            t = np.asarray(t_ns, np.int64)
            sec = t // cdr.NS_PER_S  # floor division and remainder, as cdr._split
            if n and (sec.min() < _INT32[0] or sec.max() > _INT32[1]):
                raise ValueError(f"{self.type_name}: a stamp's seconds do not fit builtin_interfaces/Time's int32")
            rec["sec"] = sec
            rec["nsec"] = t - sec * cdr.NS_PER_S
        for name, columns in self._columns:
            rec[name] = values[:, columns]
        return raw.tobytes()

    def decode(self, data: bytes) -> Tuple[Optional[np.ndarray], np.ndarray]:
        """Inverse of `encode`: (stamps in ns or None, values (n, width)) of `length`-byte messages
        back to back. ValueError unless every message is this layout's: little-endian CDR of the same
        length whose bytes outside the stamp, the float64 fields and the alignment gaps are the
        template's (frame_id, names, labels, sequence lengths)."""
        if len(data) % self.length:
            raise ValueError(f"{self.type_name}: {len(data)} bytes are not messages of {self.length} bytes")
        raw = np.frombuffer(data, np.uint8).reshape(-1, self.length)
        if not (raw[:, self._constant] == self._template[self._constant]).all():
            raise ValueError(f"{self.type_name}: a message's constant part differs from the layout's")
        rec = raw.view(self._dtype).reshape(len(raw))
        values = np.empty((len(raw), self.width))
        for name, columns in self._columns:
            values[:, columns] = rec[name]
        if not self.stamped:
            return None, values
        return rec["sec"].astype(np.int64) * cdr.NS_PER_S + rec["nsec"], values

    def split(self, data: bytes) -> List[bytes]:
        """The messages of an `encode` result."""
        step = self.length
        return [data[i:i + step] for i in range(0, len(data), step)]


def _stamped(type_name: str, frame_id: str, doubles: int) -> BatchEncoder:
    st, frame, layout = cdr._stamped(frame_id, doubles)
    return BatchEncoder(type_name, st.pack(cdr.CDR_LE, 0, 0, frame, *([0.0] * doubles)), layout, True)


def wrench_stamped(frame_id: str = BASE_FRAME) -> BatchEncoder:
    """geometry_msgs/WrenchStamped: force xyz, torque xyz."""
    return _stamped("geometry_msgs/msg/WrenchStamped", frame_id, 6)


def pose_stamped(frame_id: str = BASE_FRAME) -> BatchEncoder:
    """geometry_msgs/PoseStamped: position xyz, quaternion xyzw."""
    return _stamped("geometry_msgs/msg/PoseStamped", frame_id, 7)


def point_stamped(frame_id: str = BASE_FRAME) -> BatchEncoder:
    """geometry_msgs/PointStamped (and Vector3Stamped: the same bytes)."""
    return _stamped("geometry_msgs/msg/PointStamped", frame_id, 3)


vector3_stamped = point_stamped


def clock() -> BatchEncoder:
    """rosgraph_msgs/Clock: the stamp only (width 0)."""
    return BatchEncoder("rosgraph_msgs/msg/Clock", cdr.clock(0), cdr._CLOCK_LAYOUT, True)


def joint_state(names: Sequence[str], counts: Tuple[int, int, int], frame_id: str = "") -> BatchEncoder:
    """sensor_msgs/JointState with `counts` = (positions, velocities, efforts): values are
    those sequences one after the other."""
    names = tuple(names)
    counts = tuple(int(c) for c in counts)
    template = cdr.joint_state(0, names, *([0.0] * c for c in counts), frame_id=frame_id)
    return BatchEncoder("sensor_msgs/msg/JointState", template,
                        cdr._joint_state_layout(frame_id, names, counts)[3], True)


def float64_multi_array(dims, n: int) -> BatchEncoder:
    """std_msgs/Float64MultiArray of `n` values with the layout dimensions `dims` (as `cdr`)."""
    if isinstance(dims, str):
        dims = ((dims, n, n),)
    template = cdr.float64_multi_array(dims, [0.0] * n)
    return BatchEncoder("std_msgs/msg/Float64MultiArray", template, cdr._multi_array_layout(dims, n)[2], False)
