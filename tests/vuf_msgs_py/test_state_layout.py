"""The labelled /impedance/state layout round-trips through a real Float64MultiArray."""
import pytest
from rclpy.serialization import deserialize_message, serialize_message
from std_msgs.msg import Float64MultiArray

from vuf_msgs_py import state_layout


def test_round_trip_through_cdr():
    values = {name: float(i) * 1.5 - 3.0 for i, name in enumerate(state_layout.IMPEDANCE_STATE_LABELS)}
    msg = state_layout.to_message(values)
    back = deserialize_message(serialize_message(msg), Float64MultiArray)
    assert state_layout.from_message(back) == values
    assert back.layout.dim[0].size == len(values)


def test_missing_label_named():
    values = {name: 0.0 for name in state_layout.IMPEDANCE_STATE_LABELS if name != "alpha"}
    with pytest.raises(KeyError, match="alpha"):
        state_layout.pack(values)


def test_length_mismatch_refused():
    with pytest.raises(ValueError, match="2 labels but data has 3"):
        state_layout.unpack("a,b", [1.0, 2.0, 3.0])


def test_one_dimension_per_label_names_each_value():
    """dim[i].label names data[i] (what a Foxglove or PlotJuggler user reads beside the index),
    and the layout stays valid geometry for N values: strides are products of the sizes after."""
    labels = state_layout.IMPEDANCE_STATE_LABELS
    values = {name: float(i) for i, name in enumerate(labels)}
    msg = deserialize_message(serialize_message(state_layout.to_message(values)), Float64MultiArray)
    assert [d.label for d in msg.layout.dim] == list(labels)
    assert [d.label for d in msg.layout.dim].index("f_r") == 15 and msg.data[15] == values["f_r"]
    sizes = [d.size for d in msg.layout.dim]
    for i, d in enumerate(msg.layout.dim):
        product = 1
        for s in sizes[i:]:
            product *= s
        assert d.stride == product
    assert msg.layout.dim[0].stride == len(msg.data) == len(labels)


def test_old_comma_joined_label_still_reads():
    assert state_layout.unpack("t,d,k", [0.5, 40.0, 0.0]) == {"t": 0.5, "d": 40.0, "k": 0.0}
    assert state_layout.unpack(["t,d,k"], [0.5, 40.0, 0.0]) == {"t": 0.5, "d": 40.0, "k": 0.0}


def test_stamp_is_t_in_ns():
    from vuf_msgs_py import cdr

    values = {name: 1.0 for name in state_layout.IMPEDANCE_STATE_LABELS}
    values["t"] = 12_345_678_002 / 1e9
    assert state_layout.stamp_ns(cdr.float64_multi_array(*state_layout.pack(values))) == 12_345_678_002
    assert state_layout.stamp_ns(cdr.float64_multi_array("t,d", [0.004, 1.0])) == 4_000_000
    assert state_layout.stamp_ns(cdr.float64_multi_array("d,t", [0.004, 1.0])) is None
    assert state_layout.stamp_ns(b"\x00\x01\x00\x00") is None
    assert state_layout.stamp_ns(cdr.float64_multi_array("t,d", [float("nan"), 1.0])) is None
    assert state_layout.stamp_ns(cdr.float64_multi_array("t,d", [float("inf"), 1.0])) is None


def test_from_cdr_reads_the_bytes_as_from_message_reads_the_message():
    from rclpy.serialization import serialize_message
    from vuf_msgs_py import state_layout as sl

    values = {label: float(i) * 0.5 - 3.0 for i, label in enumerate(sl.IMPEDANCE_STATE_LABELS)}
    msg = sl.to_message(values)
    assert sl.from_cdr(serialize_message(msg)) == sl.from_message(msg) == values
