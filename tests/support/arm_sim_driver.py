"""Test helper: arm_sim as a real lockstep process, with the test playing ik_pid.

`drive_arm_sim` starts arm_sim for `steps` steps, calls `answer(stamp_ns, publisher)` for every
joint state (the test publishes its torque command(s) with the publisher), and returns once
arm_sim has exited and its final /diagnostics report arrived.
"""
import time
from typing import Callable, Dict, List, Tuple

from diagnostic_msgs.msg import DiagnosticArray
from sensor_msgs.msg import JointState

from vuf_msgs_py import messages, topics
from vuf_msgs_py.qos import qos_for


def drive_arm_sim(launch, ros_probe, answer: Callable[[int, object], None],
                  steps: int) -> Tuple[Dict[int, List[float]], List[Tuple[int, object]], object]:
    """({stamp: effort arm_sim reported}, [(stamp, arm_sim DiagnosticStatus)], the process)."""
    _context, node, executor = ros_probe
    joints, diags = {}, []
    pub = node.create_publisher(JointState, topics.TORQUE_CMD, qos_for(topics.TORQUE_CMD))

    def on_joints(msg):
        stamp = messages.stamp_ns(msg.header.stamp)
        joints[stamp] = list(msg.effort)
        answer(stamp, pub)

    node.create_subscription(JointState, topics.JOINT_STATES, on_joints, qos_for(topics.JOINT_STATES))
    node.create_subscription(DiagnosticArray, topics.DIAGNOSTICS,
                             lambda m: diags.extend((messages.stamp_ns(m.header.stamp), s) for s in m.status
                                                    if s.name == "arm_sim"), qos_for(topics.DIAGNOSTICS))
    # wait=False: the probe answers every state while waiting, so arm_sim can finish all its steps
    # and exit 0 before its node name is discovered (seen once on a loaded machine); the loop below
    # waits for the run's last report instead
    sim = launch.start("arm_sim", "-p", f"duration:={steps * 0.002}", "-p", "environment.x_e:=0.9",
                       "-p", "wait_for_matches:=['/joint_torque_cmd=1', '/joint_states=1', '/diagnostics=1']",
                       wait=False)
    deadline = time.monotonic() + 60.0
    while sim.poll() is None or not any(dict((kv.key, kv.value) for kv in s.values)["step"] == str(steps)
                                        for _t, s in diags):
        assert time.monotonic() < deadline, "arm_sim did not finish"
        executor.spin_once(timeout_sec=0.02)
    assert sim.poll() == 0, sim.stderr_tail()
    return joints, diags, sim
