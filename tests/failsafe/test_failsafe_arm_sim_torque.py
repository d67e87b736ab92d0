"""arm_sim as a real process in lockstep, with this test playing ik_pid: a torque command with a
non-finite value, the wrong joint names or the wrong length is refused: arm_sim applies zero
torque for that step only (the effort it reports in the next joint state), counts it, and
reports the reason on /diagnostics at once; good commands are applied as sent."""
import math
import sys
from pathlib import Path

from vuf_description.model import JOINT_NAMES
from vuf_msgs_py import messages

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "support"))
from arm_sim_driver import drive_arm_sim  # noqa: E402

STEPS = 60
GOOD = [0.5, -1.0, 0.8, -0.1, 0.05, 0.01]  # N*m, within every effort limit
NAMES = list(JOINT_NAMES)


def _command(k):
    """(names, effort, why refused or None) of the command answering step k."""
    kind = k % 10
    if kind == 3:
        return NAMES, GOOD[:2] + [math.nan] + GOOD[3:], "non-finite torque"
    if kind == 5:
        return NAMES[::-1], GOOD, "joint names"
    if kind == 7:
        return NAMES, GOOD[:5], "effort has 5 values"
    if kind == 8:
        return NAMES, [math.inf] + GOOD[1:], "non-finite torque"
    return NAMES, GOOD, None


def test_bad_torque_commands_get_zero_torque_for_their_step(launch, ros_probe):
    def answer(stamp, pub):
        names, effort, _why = _command(stamp // 2_000_000)
        pub.publish(messages.joint_state(stamp, names, effort=effort))

    joints, diags, _sim = drive_arm_sim(launch, ros_probe, answer, STEPS)
    assert sorted(joints) == [k * 2_000_000 for k in range(STEPS)]  # states 0 .. STEPS-1, all answered
    bad = [k for k in range(STEPS) if _command(k)[2]]
    for k in range(STEPS - 1):
        applied = joints[(k + 1) * 2_000_000]  # effort of state k+1: the torque applied over step k
        assert applied == ([0.0] * 6 if k in bad else GOOD), (k, applied)
    final = dict((kv.key, kv.value) for kv in diags[-1][1].values)
    assert final["refused_commands"] == str(len(bad)) and final["missed_commands"] == "0", final
    assert f"{len(bad)} refused" in diags[-1][1].message and "zero torque" in diags[-1][1].message
    # reported at once: at the first refusal and whenever the reason's kind changes
    at_once = {t: s.message for t, s in diags if t // 2_000_000 in bad}
    first = bad[0] * 2_000_000
    assert first in at_once and "non-finite torque" in at_once[first], at_once
    assert (5 * 2_000_000) in at_once and "joint names" in at_once[5 * 2_000_000]
    assert (7 * 2_000_000) in at_once and "effort has 5 values" in at_once[7 * 2_000_000]
    assert len(diags) <= 1 + len(bad) + 2, "no more than one report per refusal, plus periodic and final"
