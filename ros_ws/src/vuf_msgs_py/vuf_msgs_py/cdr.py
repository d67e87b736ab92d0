"""CDR bytes of the graph's per-step messages, without rosidl message objects.

The graph publishes nine messages per 2 ms step. Building each as a rosidl object and having
rclpy serialize it costs 40-60 µs in Python; packing the same bytes with one precompiled
`struct.Struct` costs 0.3-4 µs. Nodes publish these bytes (`Publisher.publish` takes
`bytes`) and read what they subscribe to with the decoders here (`raw=True` subscriptions),
and the core backend writes them to its bag: both backends record identical bytes.

The layout is plain CDR (XCDR1) as Fast-CDR writes it for rmw_fastrtps: a 4-byte
encapsulation header, then every primitive aligned to its size counted from the end of that
header; strings are a uint32 length (with the NUL) and the bytes; sequences a uint32 count
and the elements. Padding is written as zero bytes (rclpy leaves it uninitialised, and its
buffers can end in a few spare bytes). tests/vuf_msgs_py/test_cdr.py checks every encoder
byte for byte against rosbags' CDR serializer and through rclpy's deserializer, and every
decoder on bytes rclpy and rosbags wrote, little- and big-endian.
"""
from __future__ import annotations

import struct
from typing import Dict, List, NamedTuple, Sequence, Tuple

from .topics import BASE_FRAME

NS_PER_S = 1_000_000_000
CDR_LE = b"\x00\x01\x00\x00"
CDR_BE = b"\x00\x00\x00\x00"


class Field(NamedTuple):
    """A primitive of a layout: its byte offset in the message (header included), struct code, count."""
    offset: int
    code: str
    count: int


class Layout:
    """A struct format built field by field with CDR alignment (pad bytes as `x`: zeros)."""

    def __init__(self, endian: str = "<", offset: int = 0) -> None:
        self.parts: List[str] = [endian + ("4s" if offset == 0 else "")]
        self.offset = offset  # counted from the end of the encapsulation header
        self.fields: List[Field] = []  # the primitives, where they are in the message (batch encoding)
        self.pads: List[Tuple[int, int]] = []  # (offset in the message, length) of each alignment gap

    def align(self, size: int) -> None:
        pad = (-self.offset) % size
        if pad:
            self.parts.append(f"{pad}x")
            self.pads.append((4 + self.offset, pad))
            self.offset += pad

    def primitive(self, code: str, size: int, count: int = 1) -> None:
        self.align(size)
        self.fields.append(Field(4 + self.offset, code, count))
        self.parts.append(f"{count}{code}")
        self.offset += size * count

    def constant(self, raw: bytes, align: int = 4) -> bytes:
        """Append bytes that never change (a string or a block of them) as one `s` field."""
        self.align(align)
        self.parts.append(f"{len(raw)}s")
        self.offset += len(raw)
        return raw

    def string(self, text: str) -> bytes:
        return self.constant(_string_bytes(text))

    def string_sequence(self, names: Sequence[str]) -> bytes:
        """A string[] that never changes, inner padding included, as one `s` field."""
        self.align(4)
        start = self.offset
        out = bytearray(struct.pack("<I", len(names)))
        for name in names:
            pad = (-(start + len(out))) % 4
            if pad:
                self.pads.append((4 + start + len(out), pad))
            out += b"\0" * pad + _string_bytes(name)
        return self.constant(bytes(out))

    def float64_sequence(self, count: int) -> None:
        self.primitive("I", 4)
        if count:  # alignment belongs to the first element: none for an empty sequence
            self.primitive("d", 8, count)

    def header(self, frame_id: str) -> bytes:
        self.primitive("i", 4)
        self.primitive("I", 4)
        return self.string(frame_id)

    def compile(self) -> struct.Struct:
        return struct.Struct("".join(self.parts))


def _string_bytes(text: str) -> bytes:
    if "\0" in text:
        raise ValueError(f"{text!r}: a ROS string cannot hold a NUL character")
    raw = text.encode("utf-8") + b"\0"
    return struct.pack("<I", len(raw)) + raw


def _floats(values: Sequence[float]) -> list:
    """Python floats of a sequence or numpy array (`tolist` is ~10× faster than float() per item)."""
    tolist = getattr(values, "tolist", None)
    return tolist() if tolist is not None else [float(v) for v in values]


def _split(t_ns: int) -> Tuple[int, int]:
    return int(t_ns // NS_PER_S), int(t_ns % NS_PER_S)


_STAMPED: Dict[tuple, Tuple[struct.Struct, bytes, List[Field]]] = {}


def _stamped(frame_id: str, doubles: int) -> Tuple[struct.Struct, bytes, List[Field]]:
    """Header + `doubles` float64 fields: WrenchStamped (6), PoseStamped (7), Point/Vector3Stamped (3)."""
    key = (frame_id, doubles)
    if key not in _STAMPED:
        layout = Layout()
        frame = layout.header(frame_id)
        layout.primitive("d", 8, doubles)
        _STAMPED[key] = (layout.compile(), frame, layout)
    return _STAMPED[key]


def wrench_stamped(t_ns: int, force: Sequence[float], torque: Sequence[float] = (0.0, 0.0, 0.0),
                   frame_id: str = BASE_FRAME) -> bytes:
    """geometry_msgs/WrenchStamped."""
    st, frame, _ = _stamped(frame_id, 6)
    sec, nsec = _split(t_ns)
    return st.pack(CDR_LE, sec, nsec, frame, float(force[0]), float(force[1]), float(force[2]),
                   float(torque[0]), float(torque[1]), float(torque[2]))


def pose_stamped(t_ns: int, position: Sequence[float], quaternion: Sequence[float],
                 frame_id: str = BASE_FRAME) -> bytes:
    """geometry_msgs/PoseStamped; `quaternion` is (x, y, z, w)."""
    st, frame, _ = _stamped(frame_id, 7)
    sec, nsec = _split(t_ns)
    return st.pack(CDR_LE, sec, nsec, frame, float(position[0]), float(position[1]), float(position[2]),
                   float(quaternion[0]), float(quaternion[1]), float(quaternion[2]), float(quaternion[3]))


def point_stamped(t_ns: int, p: Sequence[float], frame_id: str = BASE_FRAME) -> bytes:
    """geometry_msgs/PointStamped (and Vector3Stamped: the same bytes)."""
    st, frame, _ = _stamped(frame_id, 3)
    sec, nsec = _split(t_ns)
    return st.pack(CDR_LE, sec, nsec, frame, float(p[0]), float(p[1]), float(p[2]))


vector3_stamped = point_stamped

_CLOCK_LAYOUT = Layout()
_CLOCK_LAYOUT.primitive("i", 4)
_CLOCK_LAYOUT.primitive("I", 4)
_CLOCK = _CLOCK_LAYOUT.compile()


def clock(t_ns: int) -> bytes:
    """rosgraph_msgs/Clock."""
    sec, nsec = _split(t_ns)
    return _CLOCK.pack(CDR_LE, sec, nsec)


_JOINT_STATE: Dict[tuple, Tuple[struct.Struct, bytes, bytes, List[Field]]] = {}


def _joint_state_layout(frame_id: str, names: Tuple[str, ...], counts: Tuple[int, int, int]):
    key = (frame_id, names, counts)
    if key not in _JOINT_STATE:
        layout = Layout()
        frame = layout.header(frame_id)
        block = layout.string_sequence(names)
        for count in counts:
            layout.float64_sequence(count)
        _JOINT_STATE[key] = (layout.compile(), frame, block, layout)
    return _JOINT_STATE[key]


def joint_state(t_ns: int, names: Sequence[str], position: Sequence[float] = (), velocity: Sequence[float] = (),
                effort: Sequence[float] = (), frame_id: str = "") -> bytes:
    """sensor_msgs/JointState."""
    position, velocity, effort = _floats(position), _floats(velocity), _floats(effort)
    counts = (len(position), len(velocity), len(effort))
    st, frame, block, _ = _joint_state_layout(frame_id, tuple(names), counts)
    sec, nsec = _split(t_ns)
    return st.pack(CDR_LE, sec, nsec, frame, block, counts[0], *position, counts[1], *velocity, counts[2], *effort)


_MULTI_ARRAY: Dict[tuple, Tuple[struct.Struct, tuple, List[Field]]] = {}


def float64_multi_array(dims, data: Sequence[float]) -> bytes:
    """std_msgs/Float64MultiArray with the layout dimensions `dims`, (label, size, stride)
    each (a string: one dimension of that label, size = stride = len(data)); data_offset 0."""
    data = _floats(data)
    n = len(data)
    if isinstance(dims, str):
        dims = ((dims, n, n),)
    st, head, _ = _multi_array_layout(dims, n)
    return st.pack(CDR_LE, *head, 0, n, *data)


def _multi_array_layout(dims, n: int) -> Tuple[struct.Struct, tuple, List[Field]]:
    key = (tuple(dims), n)
    if key not in _MULTI_ARRAY:
        if len(_MULTI_ARRAY) >= _MAX_TEMPLATES:  # a stream of ever-new layouts must not grow memory
            _MULTI_ARRAY.clear()
        layout = Layout()
        layout.primitive("I", 4)  # dimension count
        head: list = [len(dims)]
        for label, size, stride in dims:
            head += [layout.string(label), size, stride]
            layout.primitive("I", 4, 2)
        layout.primitive("I", 4)  # data_offset
        layout.float64_sequence(n)
        _MULTI_ARRAY[key] = (layout.compile(), tuple(head), layout)
    return _MULTI_ARRAY[key]


# Decoding: any valid CDR of these types (any frame_id, names or lengths, either byte order).

class Stamped(NamedTuple):
    t_ns: int
    frame_id: str
    values: Tuple[float, ...]  # wrench: fx fy fz tx ty tz; point/vector3: x y z; pose: x y z qx qy qz qw


class JointStateSample(NamedTuple):
    t_ns: int
    frame_id: str
    name: Tuple[str, ...]
    position: Tuple[float, ...]
    velocity: Tuple[float, ...]
    effort: Tuple[float, ...]


class Reader:
    """Reads CDR fields in order; ValueError (naming the type and offset) on truncated or bad bytes."""

    def __init__(self, data: bytes, type_name: str) -> None:
        self.data, self.type_name = data, type_name
        if len(data) < 4 or data[0] != 0 or data[1] not in (0, 1):
            raise ValueError(f"{type_name}: not plain CDR (encapsulation header {bytes(data[:4])!r})")
        self.endian = "<" if data[1] == 1 else ">"
        self.offset = 0

    def _take(self, code: str, size: int, count: int = 1) -> tuple:
        self.offset += (-self.offset) % size
        start = 4 + self.offset
        if start + size * count > len(self.data):
            raise ValueError(f"{self.type_name}: {len(self.data)} bytes end inside a field at offset {start}")
        self.offset += size * count
        return struct.unpack_from(f"{self.endian}{count}{code}", self.data, start)

    def uint32(self) -> int:
        return self._take("I", 4)[0]

    def float64s(self, count: int) -> Tuple[float, ...]:
        return self._take("d", 8, count) if count else ()

    def float64_sequence(self) -> Tuple[float, ...]:
        count = self.uint32()
        if count > len(self.data):
            raise ValueError(f"{self.type_name}: sequence length {count} is longer than the message")
        return self.float64s(count)

    def string(self) -> str:
        length = self.uint32()
        start = 4 + self.offset
        if length == 0 or start + length > len(self.data) or self.data[start + length - 1] != 0:
            raise ValueError(f"{self.type_name}: bad string of length {length} at offset {start}")
        self.offset += length
        return bytes(self.data[start:start + length - 1]).decode("utf-8")

    def header(self) -> Tuple[int, str]:
        sec, nsec = self._take("i", 4)[0], self.uint32()
        return sec * NS_PER_S + nsec, self.string()


class _Template(NamedTuple):
    """The layout of the last message read of one type and length: the next with the same
    length, byte order and constant part (header frame, names) is read with one unpack."""
    length: int
    head: bytes
    prefix: bytes  # data[12:split]: the frame_id (and names) as bytes
    split: int
    rest: struct.Struct  # data[split:]
    stamp: struct.Struct  # sec, nanosec at byte 4
    frame_id: str
    names: Tuple[str, ...]
    counts: Tuple[int, ...]  # joint state: the three sequence lengths


_TEMPLATES: Dict[Tuple[str, int], _Template] = {}
_MAX_TEMPLATES = 64  # a stream of ever-new layouts must not grow memory
_STAMP = {"<": struct.Struct("<iI"), ">": struct.Struct(">iI")}


def _template(kind: str, data: bytes) -> "_Template | None":
    tpl = _TEMPLATES.get((kind, len(data)))
    if tpl is None or data[:4] != tpl.head or data[12:tpl.split] != tpl.prefix:
        return None
    return tpl


def _remember(kind: str, tpl: _Template) -> None:
    if len(_TEMPLATES) >= _MAX_TEMPLATES:
        _TEMPLATES.clear()
    _TEMPLATES[(kind, tpl.length)] = tpl


def read_stamped(data: bytes, type_name: str, doubles: int) -> Stamped:
    """A Header followed by `doubles` float64 (WrenchStamped 6, PoseStamped 7, Point/Vector3Stamped 3)."""
    tpl = _template(type_name, data)
    if tpl is not None:
        sec, nsec = tpl.stamp.unpack_from(data, 4)
        return Stamped(sec * NS_PER_S + nsec, tpl.frame_id, tpl.rest.unpack_from(data, tpl.split))
    r = Reader(data, type_name)
    t_ns, frame_id = r.header()
    split = 4 + r.offset
    values = r.float64s(doubles)
    rest = Layout(r.endian, split - 4)
    rest.primitive("d", 8, doubles)
    _remember(type_name, _Template(len(data), bytes(data[:4]), bytes(data[12:split]), split, rest.compile(),
                                   _STAMP[r.endian], frame_id, (), ()))
    return Stamped(t_ns, frame_id, values)


def read_wrench_stamped(data: bytes) -> Stamped:
    return read_stamped(data, "geometry_msgs/msg/WrenchStamped", 6)


def read_pose_stamped(data: bytes) -> Stamped:
    """values = (px, py, pz, qx, qy, qz, qw)."""
    return read_stamped(data, "geometry_msgs/msg/PoseStamped", 7)


def read_vector3_stamped(data: bytes) -> Stamped:
    return read_stamped(data, "geometry_msgs/msg/Vector3Stamped", 3)


def read_joint_state(data: bytes) -> JointStateSample:
    kind = "sensor_msgs/msg/JointState"
    tpl = _template(kind, data)
    if tpl is not None:
        sec, nsec = tpl.stamp.unpack_from(data, 4)
        v = tpl.rest.unpack_from(data, tpl.split)
        n1, n2, n3 = tpl.counts
        if (v[0], v[1 + n1], v[2 + n1 + n2]) == tpl.counts:
            return JointStateSample(sec * NS_PER_S + nsec, tpl.frame_id, tpl.names, v[1:1 + n1],
                                    v[2 + n1:2 + n1 + n2], v[3 + n1 + n2:])
    r = Reader(data, kind)
    t_ns, frame_id = r.header()
    count = r.uint32()
    if count > len(data):
        raise ValueError(f"{kind}: {count} names is longer than the message")
    names = tuple(r.string() for _ in range(count))
    split = 4 + r.offset
    sample = JointStateSample(t_ns, frame_id, names, r.float64_sequence(), r.float64_sequence(), r.float64_sequence())
    counts = (len(sample.position), len(sample.velocity), len(sample.effort))
    rest = Layout(r.endian, split - 4)
    for n in counts:
        rest.float64_sequence(n)
    _remember(kind, _Template(len(data), bytes(data[:4]), bytes(data[12:split]), split, rest.compile(),
                              _STAMP[r.endian], frame_id, names, counts))
    return sample


_MULTI_ARRAY_READ: Dict[int, Tuple[bytes, List[str], struct.Struct, int]] = {}


def read_float64_multi_array(data: bytes) -> Tuple[List[str], Tuple[float, ...]]:
    """(dimension labels, data) of std_msgs/Float64MultiArray bytes. The layout part of the
    last message of each length (its bytes up to the data) is kept: a message that starts with
    the same bytes is read with one unpack (a bag's /impedance/state: 41 labels, 1 ms → 3 µs)."""
    known = _MULTI_ARRAY_READ.get(len(data))
    if known is not None and data.startswith(known[0]):
        return list(known[1]), known[2].unpack_from(data, known[3])
    r = Reader(data, "std_msgs/msg/Float64MultiArray")
    count = r.uint32()
    if count > len(data):
        raise ValueError(f"std_msgs/msg/Float64MultiArray: {count} dimensions is longer than the message")
    labels = []
    for _ in range(count):
        labels.append(r.string())
        r.uint32()
        r.uint32()
    r.uint32()  # data_offset
    split = 4 + r.offset  # the data count: part of the constant prefix
    values = r.float64_sequence()
    rest = Layout(r.endian, split - 4)
    rest.float64_sequence(len(values))
    if len(_MULTI_ARRAY_READ) >= _MAX_TEMPLATES:
        _MULTI_ARRAY_READ.clear()
    # the prefix ends after the count; the values start at their alignment after it
    count_end = split + 4
    first = rest.fields[1].offset if len(values) else count_end
    _MULTI_ARRAY_READ[len(data)] = (bytes(data[:count_end]), list(labels),
                                    struct.Struct(f"{r.endian}{len(values)}d"), first)
    return labels, values


def leading_time_ns(data: bytes) -> int:
    """The builtin_interfaces/Time that starts a message (a Header's stamp, a Clock's clock),
    in ns; ValueError when the bytes are too short or not plain CDR."""
    if len(data) < 12 or data[0] != 0 or data[1] not in (0, 1):
        raise ValueError(f"not plain CDR with a leading time ({len(data)} bytes)")
    sec, nsec = _STAMP["<" if data[1] == 1 else ">"].unpack_from(data, 4)
    return sec * NS_PER_S + nsec
