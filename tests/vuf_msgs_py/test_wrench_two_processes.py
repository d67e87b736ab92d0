"""WrenchStamped travels between two real processes with its values intact."""
import sys
import time
from pathlib import Path

from geometry_msgs.msg import WrenchStamped

from vuf_msgs_py.qos import qos_for
from vuf_msgs_py.topics import WRENCH

TALKER = Path(__file__).resolve().parents[1] / "support" / "wrench_talker.py"


def test_wrench_between_processes(launch, ros_probe):
    _context, node, executor = ros_probe
    received = []
    node.create_subscription(WrenchStamped, WRENCH, received.append, qos_for(WRENCH))
    proc = launch.start("wrench_talker", cmd=[sys.executable, str(TALKER)])
    deadline = time.monotonic() + 20.0
    while len(received) < 5 and time.monotonic() < deadline:
        executor.spin_once(timeout_sec=0.05)
    assert len(received) >= 5, f"only {len(received)} messages arrived"
    for msg in received:
        i = msg.header.stamp.sec
        assert msg.header.stamp.nanosec == 1000 * i
        assert msg.header.frame_id == "base_link"
        assert msg.wrench.force.x == 0.5 * i
        assert msg.wrench.force.y == -1.25
        assert msg.wrench.force.z == 1e-3 * i
        assert msg.wrench.torque.z == 3.0
    stamps = [m.header.stamp.sec for m in received]
    assert stamps == sorted(stamps)
    result = proc.stop()
    assert result.signal_used == "SIGINT" and result.returncode == 0, (result, proc.stderr_tail())
