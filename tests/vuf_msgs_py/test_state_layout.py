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
