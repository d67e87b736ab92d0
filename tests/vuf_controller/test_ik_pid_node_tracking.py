"""arm_sim + ik_pid as real processes, zero offset: the tool follows the reference (2 cm/s
along y) with position error <= 1 mm after 0.5 s, in free space, on every shipped arm. ik_pid
is given nothing of the arm but what arm_sim publishes on /robot_description (and, for the
UR5e, the PID gains of vuf_bringup/arms/ur5e.yaml)."""
import math
import time

import pytest

from geometry_msgs.msg import PoseStamped

from vuf_bringup import scenario as scenarios
from vuf_bringup.orchestrator import initial_positions
from vuf_msgs_py import messages, topics
from vuf_msgs_py.qos import qos_for

DURATION = 2.0


def _arm_args(name: str):
    """(ik_pid args, arm_sim args) for arm `name`: its PID defaults and its start pose."""
    if name == "kong_huang":
        return [], []
    gains = scenarios.arm_defaults(name)["pid"]
    ik_pid = [a for key, values in gains.items() for a in ("-p", f"pid.{key}:={list(values)}")]
    q0 = initial_positions(scenarios.load("plane", [f"plant.arm={name}"]))
    return ik_pid, ["-p", f"plant.arm:={name}", "-p", f"initial_positions:={q0}"]


@pytest.mark.parametrize("arm", ["kong_huang", "ur5e"])
def test_free_space_tracking(arm, launch, ros_probe):
    _context, node, executor = ros_probe
    poses, refs = {}, {}
    node.create_subscription(PoseStamped, topics.EE_POSE,
                             lambda m: poses.__setitem__(messages.stamp_ns(m.header.stamp), m.pose.position),
                             qos_for(topics.EE_POSE))
    node.create_subscription(PoseStamped, topics.REFERENCE_POSE,
                             lambda m: refs.__setitem__(messages.stamp_ns(m.header.stamp), m.pose.position),
                             qos_for(topics.REFERENCE_POSE))
    ik_pid_args, arm_sim_args = _arm_args(arm)
    launch.start("ik_pid", *ik_pid_args, "-p", "use_offset:=false", "-p", "use_sim_time:=true",
                 "-p", "wait_for_matches:=['/joint_torque_cmd=1', '/reference/pose=1']")
    sim = launch.start("arm_sim", *arm_sim_args, "-p", f"duration:={DURATION}",
                       "-p", "wait_for_matches:=['/joint_torque_cmd=1', '/ee_pose=1', '/joint_states=1']",
                       "-p", "environment.x_e:=0.6")  # the surface out of reach: free space
    deadline = time.monotonic() + 60.0
    while sim.poll() is None and time.monotonic() < deadline:
        executor.spin_once(timeout_sec=0.05)
    assert sim.poll() == 0, sim.stderr_tail()
    end = time.monotonic() + 5.0
    steps = int(DURATION / 0.002)
    while (len(poses) < steps or len(refs) < steps) and time.monotonic() < end:
        executor.spin_once(timeout_sec=0.05)
    assert len(poses) == steps and len(refs) == steps
    worst = 0.0
    for stamp, ref in refs.items():
        if stamp < 500_000_000:
            continue
        # The reference of step k is the target for the pose the arm reaches at step k + 1.
        pose = poses.get(stamp + 2_000_000)
        if pose is None:
            continue
        worst = max(worst, math.dist((pose.x, pose.y, pose.z), (ref.x, ref.y, ref.z)))
    assert worst <= 1e-3, f"{arm}: tool position error {worst * 1e3:.3f} mm > 1 mm"
    print(f"{arm}: worst free-space tracking error {worst * 1e3:.4f} mm")
    # the reference really moves at 2 cm/s along +y
    first, last = refs[min(refs)], refs[max(refs)]
    assert math.isclose(last.y - first.y, 0.02 * (DURATION - 0.002), rel_tol=1e-9)
