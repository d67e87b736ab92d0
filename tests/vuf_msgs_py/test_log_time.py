"""Every graph topic has a log-time rule, and the rule reads the time the core backend logs."""
import pytest

from vuf_msgs_py import cdr, log_time, state_layout, topics


def test_every_topic_has_a_reader():
    for name in topics.TOPICS:
        assert callable(log_time.reader(name))


@pytest.mark.parametrize("name,data,expected", [
    (topics.WRENCH, cdr.wrench_stamped(1_234_000_000, (5.0, 0.0, 0.0)), 1_234_000_000),
    (topics.CLOCK_TOPIC, cdr.clock(2_002_000_000), 2_002_000_000),
    (topics.JOINT_STATES, cdr.joint_state(8_000_000, ["j1"], [0.1], [0.0], [1.0]), 8_000_000),
    (topics.OFFSET, cdr.vector3_stamped(6_000_000, (0.001, 0.0, 0.0)), 6_000_000),
    (topics.IMPEDANCE_STATE, cdr.float64_multi_array(*state_layout.pack(
        {n: (0.006 if n == "t" else 1.0) for n in state_layout.IMPEDANCE_STATE_LABELS})), 6_000_000),
    (topics.ROBOT_DESCRIPTION, b"\x00\x01\x00\x00\x05\x00\x00\x00<urdf\x00", 0),
    (topics.WRENCH, b"\x00\x01", None),  # unreadable: the recorder's clock then
])
def test_reader_returns_the_message_time(name, data, expected):
    assert log_time.reader(name)(data) == expected
