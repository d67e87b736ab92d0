"""`runtime.Slices`: the node loop's executor returns between slices even while a lockstep chain
keeps it busy (the wheel's EventsExecutor does not return at its timeout then), and an idle
executor returns at the timeout."""
import time

import pytest
from std_msgs.msg import Int64

from vuf_msgs_py.runtime import Slices


def _matched(node, executor, publishers) -> None:
    deadline = time.monotonic() + 20.0
    while not all(p.get_subscription_count() >= 1 for p in publishers):
        assert time.monotonic() < deadline, "the chain's endpoints did not match"
        executor.spin_once(timeout_sec=0.05)


@pytest.mark.timeout(60)  # a slice that never returns fails here, not the whole suite
def test_slices_return_while_a_chain_keeps_the_executor_busy(ros_probe):
    _context, node, executor = ros_probe
    ping, pong = node.create_publisher(Int64, "ping", 10), node.create_publisher(Int64, "pong", 10)
    hops = [0]

    def on_ping(msg):
        hops[0] += 1
        pong.publish(msg)

    node.create_subscription(Int64, "ping", on_ping, 10)
    node.create_subscription(Int64, "pong", ping.publish, 10)
    _matched(node, executor, (ping, pong))
    slices = Slices(node, 0.02)
    ping.publish(Int64(data=1))  # from here every callback publishes the next message
    runs = []
    for _ in range(5):
        before = hops[0]
        slices.spin(executor)
        runs.append(hops[0] - before)
    assert all(n > 0 for n in runs), f"each slice carried the chain on: {runs}"


@pytest.mark.timeout(60)
def test_an_idle_slice_returns(ros_probe):
    _context, node, executor = ros_probe
    slices = Slices(node, 0.02)
    for _ in range(3):
        slices.spin(executor)  # nothing to run: the timer or the timeout ends it
