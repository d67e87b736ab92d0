"""vuf_msgs_py.cdr against two independent CDR implementations: rosbags' serializer (byte for
byte, both byte orders) and rclpy's (Fast-CDR) serializer and deserializer (values)."""
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from rclpy.serialization import deserialize_message, serialize_message
from rosbags.typesys import Stores, get_typestore

from geometry_msgs.msg import PointStamped, PoseStamped, Vector3Stamped, WrenchStamped
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from vuf_msgs_py import cdr, messages, state_layout

TS = get_typestore(Stores.ROS2_JAZZY)
T = TS.types

finite = st.floats(allow_nan=False, allow_infinity=False, width=64)
stamps = st.integers(min_value=0, max_value=2**31 * 10**9 - 1)
text = st.text(alphabet=st.characters(blacklist_characters="\0", blacklist_categories=("Cs",)), max_size=12)  # ROS strings hold no NUL
frames = text
names = st.lists(text, max_size=7)
vectors = st.lists(finite, max_size=7)


def _header(t_ns, frame_id):
    return T["std_msgs/msg/Header"](stamp=T["builtin_interfaces/msg/Time"](sec=t_ns // 10**9, nanosec=t_ns % 10**9),
                                    frame_id=frame_id)


def _vec(cls, values):
    return T[f"geometry_msgs/msg/{cls}"](*values)


def _rosbags(msg, typename, little_endian=True) -> bytes:
    return bytes(TS.serialize_cdr(msg, typename, little_endian=little_endian))


@settings(max_examples=300, deadline=None)
@given(stamps, frames, st.lists(finite, min_size=6, max_size=6))
def test_wrench_stamped(t_ns, frame_id, w):
    ours = cdr.wrench_stamped(t_ns, w[:3], w[3:], frame_id)
    ref = T["geometry_msgs/msg/WrenchStamped"](header=_header(t_ns, frame_id), wrench=T["geometry_msgs/msg/Wrench"](
        force=_vec("Vector3", w[:3]), torque=_vec("Vector3", w[3:])))
    assert ours == _rosbags(ref, "geometry_msgs/msg/WrenchStamped")
    back = deserialize_message(ours, WrenchStamped)
    assert messages.stamp_ns(back.header.stamp) == t_ns and back.header.frame_id == frame_id
    f, tq = back.wrench.force, back.wrench.torque
    assert [f.x, f.y, f.z, tq.x, tq.y, tq.z] == w
    for raw in (serialize_message(back), _rosbags(ref, "geometry_msgs/msg/WrenchStamped", little_endian=False)):
        assert cdr.read_wrench_stamped(raw) == (t_ns, frame_id, tuple(w))


@settings(max_examples=300, deadline=None)
@given(stamps, frames, st.lists(finite, min_size=3, max_size=3))
def test_point_and_vector3_stamped(t_ns, frame_id, p):
    for kind, cls in (("Point", PointStamped), ("Vector3", Vector3Stamped)):
        field = kind.lower() if kind == "Point" else "vector"
        ref = T[f"geometry_msgs/msg/{kind}Stamped"](**{"header": _header(t_ns, frame_id), field: _vec(kind, p)})
        ours = cdr.point_stamped(t_ns, p, frame_id)
        assert ours == _rosbags(ref, f"geometry_msgs/msg/{kind}Stamped")
        back = deserialize_message(ours, cls)
        v = getattr(back, field)
        assert [v.x, v.y, v.z] == p
        assert cdr.read_vector3_stamped(serialize_message(back)) == (t_ns, frame_id, tuple(p))
        big_endian = _rosbags(ref, f"geometry_msgs/msg/{kind}Stamped", little_endian=False)
        assert cdr.read_vector3_stamped(big_endian) == (t_ns, frame_id, tuple(p))


@settings(max_examples=300, deadline=None)
@given(stamps, st.lists(finite, min_size=7, max_size=7))
def test_pose_stamped(t_ns, v):
    ref = T["geometry_msgs/msg/PoseStamped"](header=_header(t_ns, "base_link"), pose=T["geometry_msgs/msg/Pose"](
        position=_vec("Point", v[:3]), orientation=_vec("Quaternion", v[3:])))
    ours = cdr.pose_stamped(t_ns, v[:3], v[3:])
    assert ours == _rosbags(ref, "geometry_msgs/msg/PoseStamped")
    o = deserialize_message(ours, PoseStamped).pose.orientation
    assert [o.x, o.y, o.z, o.w] == v[3:]


@settings(max_examples=300, deadline=None)
@given(stamps, frames, names, vectors, vectors, vectors)
def test_joint_state(t_ns, frame_id, name, position, velocity, effort):
    ours = cdr.joint_state(t_ns, name, position, velocity, effort, frame_id)
    arr = lambda v: np.array(v, dtype=np.float64)  # noqa: E731
    ref = T["sensor_msgs/msg/JointState"](header=_header(t_ns, frame_id), name=name, position=arr(position),
                                           velocity=arr(velocity), effort=arr(effort))
    assert ours == _rosbags(ref, "sensor_msgs/msg/JointState")
    back = deserialize_message(ours, JointState)
    assert (list(back.name), list(back.position), list(back.velocity), list(back.effort)) == \
        (name, position, velocity, effort)
    expected = (t_ns, frame_id, tuple(name), tuple(position), tuple(velocity), tuple(effort))
    assert cdr.read_joint_state(serialize_message(back)) == expected  # rclpy's bytes, spare tail included
    assert cdr.read_joint_state(_rosbags(ref, "sensor_msgs/msg/JointState", little_endian=False)) == expected


@settings(max_examples=100, deadline=None)
@given(stamps)
def test_clock(t_ns):
    ours = cdr.clock(t_ns)
    ref = T["rosgraph_msgs/msg/Clock"](clock=_header(t_ns, "").stamp)
    assert ours == _rosbags(ref, "rosgraph_msgs/msg/Clock")
    assert messages.stamp_ns(deserialize_message(ours, Clock).clock) == t_ns


@settings(max_examples=100, deadline=None)
@given(text, vectors)
def test_float64_multi_array(label, data):
    ours = cdr.float64_multi_array(label, data)
    dim = T["std_msgs/msg/MultiArrayDimension"](label=label, size=len(data), stride=len(data))
    ref = T["std_msgs/msg/Float64MultiArray"](layout=T["std_msgs/msg/MultiArrayLayout"](dim=[dim], data_offset=0),
                                               data=np.array(data, dtype=np.float64))
    assert ours == _rosbags(ref, "std_msgs/msg/Float64MultiArray")
    back = deserialize_message(ours, Float64MultiArray)
    assert list(back.data) == data and back.layout.dim[0].label == label


@settings(max_examples=50, deadline=None)
@given(st.lists(st.tuples(text, st.integers(0, 2**32 - 1), st.integers(0, 2**32 - 1)), max_size=5), vectors)
def test_float64_multi_array_dimensions(dims, data):
    ours = cdr.float64_multi_array(dims, data)
    dim = T["std_msgs/msg/MultiArrayDimension"]
    ref = T["std_msgs/msg/Float64MultiArray"](
        layout=T["std_msgs/msg/MultiArrayLayout"](dim=[dim(label=a, size=b, stride=c) for a, b, c in dims],
                                                  data_offset=0),
        data=np.array(data, dtype=np.float64))
    assert ours == _rosbags(ref, "std_msgs/msg/Float64MultiArray")
    assert cdr.read_float64_multi_array(ours) == ([a for a, _b, _c in dims], tuple(data))


def test_leading_time_of_stamped_messages():
    assert cdr.leading_time_ns(cdr.wrench_stamped(3_000_000_007, (1, 2, 3))) == 3_000_000_007
    assert cdr.leading_time_ns(cdr.clock(42)) == 42
    assert cdr.leading_time_ns(cdr.joint_state(2_000_000, ["a"], [1.0])) == 2_000_000
    with pytest.raises(ValueError):
        cdr.leading_time_ns(b"\x00\x01\x00\x00\x01")


def test_impedance_state_bytes_equal_the_rosidl_message():
    values = {name: float(i) + 0.5 for i, name in enumerate(state_layout.IMPEDANCE_STATE_LABELS)}
    label, data = state_layout.pack(values)
    assert deserialize_message(cdr.float64_multi_array(label, data), Float64MultiArray) == \
        state_layout.to_message(values)


@pytest.mark.parametrize("data, reason", [
    (b"", "not plain CDR"),
    (b"\x00\x07\x00\x00" + bytes(40), "not plain CDR"),
    (cdr.wrench_stamped(1, (1.0, 2.0, 3.0))[:-1], "end inside a field"),
])
def test_bad_bytes_name_the_type(data, reason):
    with pytest.raises(ValueError, match=reason) as err:
        cdr.read_wrench_stamped(data)
    assert "WrenchStamped" in str(err.value)


def test_bad_string_and_sequence_lengths():
    good = bytearray(cdr.joint_state(5, ["j1"], [1.0]))
    bad_name = bytearray(good)
    bad_name[4 + 16 + 4:4 + 16 + 8] = (1000).to_bytes(4, "little")  # the first name's length
    with pytest.raises(ValueError, match="bad string"):
        cdr.read_joint_state(bytes(bad_name))
    bad_count = bytearray(good)
    bad_count[4 + 16:4 + 20] = (10**6).to_bytes(4, "little")  # the name count
    with pytest.raises(ValueError, match="longer than the message"):
        cdr.read_joint_state(bytes(bad_count))


def test_nul_in_a_string_is_refused():
    with pytest.raises(ValueError, match="NUL"):
        cdr.joint_state(0, ["joint\x001"])


def test_non_finite_values_pass_through_unchanged():
    """The codec carries what it is given; refusing NaN is the nodes' guards' job (DESIGN §9)."""
    raw = cdr.wrench_stamped(0, (math.nan, math.inf, -math.inf))
    values = cdr.read_wrench_stamped(raw).values
    assert math.isnan(values[0]) and values[1] == math.inf and values[2] == -math.inf


def test_the_one_unpack_path_checks_what_it_assumes():
    """After one message the reader's template reads the next of the same layout in one unpack;
    a message of the same length and names but other sequence lengths must not fool it."""
    names = ["j1", "j2"]
    first = cdr.joint_state(1, names, [1.0, 2.0], [], [3.0])
    assert cdr.read_joint_state(first).position == (1.0, 2.0)
    same_layout = cdr.joint_state(2, names, [4.0, 5.0], [], [6.0])
    assert cdr.read_joint_state(same_layout) == (2, "", ("j1", "j2"), (4.0, 5.0), (), (6.0,))
    shuffled = cdr.joint_state(3, names, [7.0], [], [8.0, 9.0])  # same length, other counts
    assert len(shuffled) == len(first)
    assert cdr.read_joint_state(shuffled) == (3, "", ("j1", "j2"), (7.0,), (), (8.0, 9.0))
    renamed = cdr.joint_state(4, ["j1", "k2"], [1.0, 2.0], [], [3.0])
    assert cdr.read_joint_state(renamed).name == ("j1", "k2")
    big_endian = _rosbags(T["sensor_msgs/msg/JointState"](
        header=_header(5, ""), name=names, position=np.array([1.0, 2.0]), velocity=np.array([], dtype=float),
        effort=np.array([3.0])), "sensor_msgs/msg/JointState", little_endian=False)
    assert cdr.read_joint_state(big_endian) == (5, "", ("j1", "j2"), (1.0, 2.0), (), (3.0,))
    for t_ns, frame in ((6, "a"), (7, "b"), (8, "abc")):
        assert cdr.read_wrench_stamped(cdr.wrench_stamped(t_ns, (t_ns, 0, 0), frame_id=frame))[:2] == (t_ns, frame)


def test_the_multi_array_unpack_path_checks_its_layout():
    """The labels of the last Float64MultiArray of a length are kept: the next with the same
    layout bytes reads in one unpack; other labels, counts or byte order of that length do not."""
    dims = (("a", 2, 2), ("b", 1, 1))
    first = cdr.float64_multi_array(dims, [1.0, 2.0])
    assert cdr.read_float64_multi_array(first) == (["a", "b"], (1.0, 2.0))
    labels, data = cdr.read_float64_multi_array(cdr.float64_multi_array(dims, [3.0, -0.0]))
    assert labels == ["a", "b"] and data == (3.0, -0.0) and math.copysign(1.0, data[1]) == -1.0
    labels.append("changed by a caller")  # the kept labels are not the caller's list
    assert cdr.read_float64_multi_array(first)[0] == ["a", "b"]
    relabelled = cdr.float64_multi_array((("c", 2, 2), ("d", 1, 1)), [5.0, 6.0])
    assert len(relabelled) == len(first) and cdr.read_float64_multi_array(relabelled) == (["c", "d"], (5.0, 6.0))
    resized = cdr.float64_multi_array((("a", 3, 3), ("b", 1, 1)), [7.0, 8.0])  # other sizes: still read right
    assert cdr.read_float64_multi_array(resized) == (["a", "b"], (7.0, 8.0))
    msg = T["std_msgs/msg/Float64MultiArray"](layout=T["std_msgs/msg/MultiArrayLayout"](
        dim=[T["std_msgs/msg/MultiArrayDimension"](label=l, size=s, stride=st) for l, s, st in dims], data_offset=0),
        data=np.array([1.5, 2.5]))
    big_endian = _rosbags(msg, "std_msgs/msg/Float64MultiArray", little_endian=False)
    assert len(big_endian) == len(first) and cdr.read_float64_multi_array(big_endian) == (["a", "b"], (1.5, 2.5))
    assert cdr.read_float64_multi_array(cdr.float64_multi_array(dims, [])) == (["a", "b"], ())
