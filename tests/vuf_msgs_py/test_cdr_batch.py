"""vuf_msgs_py.cdr_batch: a batch of messages is, byte for byte, the per-message encoder's
messages one after the other (and those are rosbags' bytes, tests/vuf_msgs_py/test_cdr.py);
rclpy's deserializer reads each of them back to the values given."""
import struct

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from rclpy.serialization import deserialize_message, serialize_message
from rosbags.typesys import Stores, get_typestore

from geometry_msgs.msg import PoseStamped, WrenchStamped
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from vuf_msgs_py import cdr, cdr_batch, messages, state_layout

TS = get_typestore(Stores.ROS2_JAZZY)
# every float64 bit pattern, NaN payloads and -0.0 included: the bytes must match, not the values
any_double = st.integers(min_value=0, max_value=2**64 - 1).map(lambda b: struct.unpack("<d", b.to_bytes(8, "little"))[0])
stamps = st.integers(min_value=0, max_value=2**31 * 10**9 - 1)
text = st.text(alphabet=st.characters(blacklist_characters="\0", blacklist_categories=("Cs",)), max_size=9)


def _batch(n, width, draw_doubles, draw_stamps):
    values = np.array([[draw_doubles() for _ in range(width)] for _ in range(n)], dtype=np.float64).reshape(n, width)
    return values, np.array([draw_stamps() for _ in range(n)], dtype=np.int64)


def _stamped_batch(kind, frame_id, n, data):
    """The CASES encoder of `kind`, its per-message encoder, and n drawn steps for it."""
    make, one = CASES[kind]
    enc = make(frame_id)
    return (enc, one, *_batch(n, enc.width, lambda: data.draw(any_double), lambda: data.draw(stamps)))


CASES = {
    "wrench": (lambda f: cdr_batch.wrench_stamped(f), lambda t, v, f: cdr.wrench_stamped(t, v[:3], v[3:], f)),
    "pose": (lambda f: cdr_batch.pose_stamped(f), lambda t, v, f: cdr.pose_stamped(t, v[:3], v[3:], f)),
    "point": (lambda f: cdr_batch.point_stamped(f), lambda t, v, f: cdr.point_stamped(t, v, f)),
    "clock": (lambda f: cdr_batch.clock(), lambda t, v, f: cdr.clock(t)),
}


@settings(max_examples=150, deadline=None)
@given(st.sampled_from(sorted(CASES)), text, st.integers(0, 6), st.data())
def test_stamped_batches_are_the_per_message_bytes(kind, frame_id, n, data):
    enc, one, values, t_ns = _stamped_batch(kind, frame_id, n, data)
    raw = enc.encode(values, t_ns)
    assert len(raw) == n * enc.length
    assert enc.split(raw) == [one(int(t), v.tolist(), frame_id) for t, v in zip(t_ns, values)]


@settings(max_examples=150, deadline=None)
@given(text, st.lists(text, max_size=7), st.tuples(*[st.integers(0, 7)] * 3), st.integers(0, 5), st.data())
def test_joint_state_batches_are_the_per_message_bytes(frame_id, names, counts, n, data):
    enc = cdr_batch.joint_state(names, counts, frame_id)
    assert enc.width == sum(counts)
    values, t_ns = _batch(n, enc.width, lambda: data.draw(any_double), lambda: data.draw(stamps))
    a, b = counts[0], counts[0] + counts[1]
    expected = [cdr.joint_state(int(t), names, v[:a], v[a:b], v[b:], frame_id) for t, v in zip(t_ns, values)]
    assert enc.split(enc.encode(values, t_ns)) == expected


@settings(max_examples=100, deadline=None)
@given(st.lists(st.tuples(text, st.integers(0, 2**32 - 1), st.integers(0, 2**32 - 1)), max_size=4),
       st.integers(0, 9), st.integers(0, 4), st.data())
def test_multi_array_batches_are_the_per_message_bytes(dims, size, n, data):
    enc = cdr_batch.float64_multi_array(dims, size)
    values, _ = _batch(n, size, lambda: data.draw(any_double), lambda: 0)
    assert enc.split(enc.encode(values)) == [cdr.float64_multi_array(dims, v) for v in values]


def test_rclpy_reads_the_batch_back():
    """The step's messages as the core backend encodes them, through rclpy's deserializer."""
    rng = np.random.default_rng(3)
    t_ns = np.array([0, 2_000_000, 1_999_999_999, 3 * 10**9 + 7], np.int64)
    wrenches = rng.normal(size=(4, 6))
    for raw, t, w in zip(cdr_batch.wrench_stamped().split(cdr_batch.wrench_stamped().encode(wrenches, t_ns)),
                         t_ns, wrenches):
        back = deserialize_message(raw, WrenchStamped)
        assert messages.stamp_ns(back.header.stamp) == t and back.header.frame_id == "base_link"
        f, q = back.wrench.force, back.wrench.torque
        assert [f.x, f.y, f.z, q.x, q.y, q.z] == w.tolist()
    poses = rng.normal(size=(4, 7))
    for raw, v in zip(cdr_batch.pose_stamped().split(cdr_batch.pose_stamped().encode(poses, t_ns)), poses):
        o = deserialize_message(raw, PoseStamped).pose.orientation
        assert [o.x, o.y, o.z, o.w] == v[3:].tolist()
    names = ("j1", "j2", "j3")
    joints = rng.normal(size=(4, 9))
    enc = cdr_batch.joint_state(names, (3, 3, 3))
    for raw, v in zip(enc.split(enc.encode(joints, t_ns)), joints):
        msg = deserialize_message(raw, JointState)
        assert tuple(msg.name) == names and list(msg.position) + list(msg.velocity) + list(msg.effort) == v.tolist()
    dims = state_layout.dimensions()
    enc = cdr_batch.float64_multi_array(dims, len(dims))
    states = rng.normal(size=(4, len(dims)))
    for raw, v in zip(enc.split(enc.encode(states)), states):
        msg = deserialize_message(raw, Float64MultiArray)
        assert list(msg.data) == v.tolist() and [d.label for d in msg.layout.dim] == list(state_layout.IMPEDANCE_STATE_LABELS)
        assert bytes(TS.serialize_cdr(TS.deserialize_cdr(raw, "std_msgs/msg/Float64MultiArray"),
                                      "std_msgs/msg/Float64MultiArray")) == raw


def test_bad_batches_are_refused():
    enc = cdr_batch.wrench_stamped()
    with pytest.raises(ValueError, match=r"shape \(n, 6\)"):
        enc.encode(np.zeros((2, 5)), np.zeros(2, np.int64))
    with pytest.raises(ValueError, match="float64"):
        enc.encode(np.zeros((2, 6), np.float32), np.zeros(2, np.int64))
    with pytest.raises(ValueError, match="2 messages need 2 stamps"):
        enc.encode(np.zeros((2, 6)), np.zeros(3, np.int64))
    with pytest.raises(ValueError, match="int32"):  # struct would refuse it one message at a time; numpy would wrap
        enc.encode(np.zeros((1, 6)), np.array([2**31 * 10**9], np.int64))
    with pytest.raises(struct.error):
        cdr.wrench_stamped(2**31 * 10**9, (0.0,) * 3)


def _bits(values) -> list:
    return np.asarray(values, np.float64).reshape(-1).view(np.uint64).tolist()


READERS = {"wrench": lambda raw: cdr.read_wrench_stamped(raw), "pose": lambda raw: cdr.read_pose_stamped(raw),
           "point": lambda raw: cdr.read_stamped(raw, "geometry_msgs/msg/PointStamped", 3)}


@settings(max_examples=150, deadline=None)
@given(st.sampled_from(sorted(READERS)), text, st.integers(0, 6), st.data())
def test_decode_reads_what_the_per_message_reader_reads(kind, frame_id, n, data):
    """decode of n per-message encodings: the stamps and every float64 bit of `cdr`'s reader."""
    enc, one, values, t_ns = _stamped_batch(kind, frame_id, n, data)
    raw = [one(int(t), v.tolist(), frame_id) for t, v in zip(t_ns, values)]
    t_back, v_back = enc.decode(b"".join(raw))
    expected = [READERS[kind](r) for r in raw]
    assert t_back.tolist() == [e.t_ns for e in expected]
    assert _bits(v_back) == _bits([e.values for e in expected]) if n else v_back.shape == (0, enc.width)


@settings(max_examples=100, deadline=None)
@given(text, st.lists(text, max_size=7), st.tuples(*[st.integers(0, 7)] * 3), st.integers(1, 5), st.data())
def test_joint_state_decode_reads_what_the_per_message_reader_reads(frame_id, names, counts, n, data):
    enc = cdr_batch.joint_state(names, counts, frame_id)
    values, t_ns = _batch(n, enc.width, lambda: data.draw(any_double), lambda: data.draw(stamps))
    a, b = counts[0], counts[0] + counts[1]
    raw = [cdr.joint_state(int(t), names, v[:a], v[a:b], v[b:], frame_id) for t, v in zip(t_ns, values)]
    t_back, v_back = enc.decode(b"".join(raw))
    samples = [cdr.read_joint_state(r) for r in raw]
    assert t_back.tolist() == [s.t_ns for s in samples]
    assert _bits(v_back) == _bits([s.position + s.velocity + s.effort for s in samples])


def test_decode_refuses_messages_of_another_layout():
    enc = cdr_batch.wrench_stamped("base_link")
    good = cdr.wrench_stamped(5, (1.0, 2.0, 3.0), (4.0, 5.0, 6.0), "base_link")
    assert enc.decode(good)[0].tolist() == [5]
    other_frame = cdr.wrench_stamped(5, (1.0, 2.0, 3.0), (4.0, 5.0, 6.0), "tool0____")  # same length
    assert len(other_frame) == len(good)
    with pytest.raises(ValueError, match="constant part"):
        enc.decode(good + other_frame)
    big_endian = bytearray(good)
    big_endian[1] = 0
    with pytest.raises(ValueError, match="constant part"):
        enc.decode(bytes(big_endian))
    with pytest.raises(ValueError, match="not messages of"):
        enc.decode(good[:-1])
    dims = state_layout.dimensions()
    state = cdr_batch.float64_multi_array(dims, len(dims))
    other = list(dims)
    other[1] = (other[1][0], 2, 1)  # a dimension's size changed: not this layout
    with pytest.raises(ValueError, match="constant part"):
        state.decode(cdr.float64_multi_array(tuple(other), [0.0] * len(dims)))


def test_decode_reads_rclpys_bytes_whatever_its_alignment_gaps_hold():
    """rclpy's serializer leaves the alignment gaps as it found them in memory: decode skips
    them (and the encapsulation options) and still refuses any other byte that differs."""
    rng = np.random.default_rng(11)
    names = ("shoulder_pan", "elbow", "wrist_1x")  # inner gaps between the names
    raws, expected = [], []
    for i in range(6):
        msg = JointState()
        msg.header.stamp.sec, msg.header.stamp.nanosec = i, 7 * i
        msg.header.frame_id = "base"
        msg.name = list(names)
        msg.position, msg.velocity, msg.effort = (rng.normal(size=k).tolist() for k in (3, 3, 2))
        raws.append(bytearray(serialize_message(msg)))
        expected.append(cdr.read_joint_state(bytes(raws[-1])))
    enc = cdr_batch.joint_state(names, (3, 3, 2), "base")
    gaps = cdr._joint_state_layout("base", names, (3, 3, 2))[3].pads
    assert gaps, "this layout has alignment gaps"
    for raw in raws:  # whatever the gaps hold
        for start, length in gaps:
            raw[start:start + length] = rng.integers(0, 256, length, dtype=np.uint8).tobytes()
    t_ns, values = enc.decode(b"".join(bytes(r) for r in raws))
    assert t_ns.tolist() == [s.t_ns for s in expected]
    assert _bits(values) == _bits([s.position + s.velocity + s.effort for s in expected])
    bad = bytearray(raws[0])
    bad[enc.length - 8 * 2 - 8] ^= 1  # the effort count, not a gap
    with pytest.raises(ValueError, match="constant part"):
        enc.decode(bytes(bad))
