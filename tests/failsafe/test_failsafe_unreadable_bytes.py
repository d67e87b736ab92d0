"""The nodes read their inputs as CDR bytes (vuf_msgs_py.cdr). Bytes that do not decode are
refused, counted and reported, never applied: arm_sim in lockstep counts an unreadable torque
command as refused and goes on waiting for a good one for the same state; the impedance stage
counts an unreadable wrench as dropped."""
import sys
from pathlib import Path

from vuf_description.model import JOINT_NAMES
from vuf_controller import safety
from vuf_controller.outer_loop import ImpedanceStage
from vuf_controller.params import ControllerParams
from vuf_msgs_py import cdr

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "support"))
from arm_sim_driver import drive_arm_sim  # noqa: E402

STEPS = 20
GOOD = [0.5, -1.0, 0.8, -0.1, 0.05, 0.01]


def test_unreadable_torque_bytes_are_refused_and_the_good_command_applied(launch, ros_probe):
    def answer(stamp, pub):
        good = cdr.joint_state(stamp, JOINT_NAMES, effort=GOOD)
        if (stamp // 2_000_000) % 4 == 1:
            pub.publish(good[:-8])  # the last effort value missing (DDS pads odd lengths to 4)
        pub.publish(good)

    joints, diags, _sim = drive_arm_sim(launch, ros_probe, answer, STEPS)
    unreadable = len([k for k in range(STEPS) if k % 4 == 1])
    final = dict((kv.key, kv.value) for kv in diags[-1][1].values)
    assert final["refused_commands"] == str(unreadable) and final["missed_commands"] == "0", final
    assert any("unreadable command" in s.message and "JointState" in s.message for _t, s in diags), \
        [s.message for _t, s in diags]
    for k in range(1, STEPS):  # every step applied the good command that followed the bad bytes
        assert joints[k * 2_000_000] == GOOD, (k, joints[k * 2_000_000])


def test_unreadable_wrench_is_counted_as_dropped():
    stage = ImpedanceStage(ControllerParams())
    stage.step(0.002, 1.0, 0.002)
    stage.drop("unreadable wrench: geometry_msgs/msg/WrenchStamped: 20 bytes end inside a field at offset 24")
    assert stage.dropped == 1
    level, text = stage.status(0.004)
    assert level == safety.WARN and "unreadable wrench" in text, (level, text)
