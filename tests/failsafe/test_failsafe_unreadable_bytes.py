"""The nodes read their inputs as CDR bytes (vuf_msgs_py.cdr). Bytes that do not decode are
refused, counted and reported, never applied: arm_sim in lockstep counts an unreadable torque
command as refused and goes on waiting for a good one for the same state; the impedance stage
counts an unreadable wrench as dropped."""
import time

from diagnostic_msgs.msg import DiagnosticArray
from sensor_msgs.msg import JointState

from vuf_arm_sim.model import JOINT_NAMES
from vuf_controller import safety
from vuf_controller.outer_loop import ImpedanceStage
from vuf_controller.params import ControllerParams
from vuf_msgs_py import cdr, messages, topics
from vuf_msgs_py.qos import qos_for

STEPS = 20
GOOD = [0.5, -1.0, 0.8, -0.1, 0.05, 0.01]


def test_unreadable_torque_bytes_are_refused_and_the_good_command_applied(launch, ros_probe):
    _context, node, executor = ros_probe
    joints, diags = {}, []
    pub = node.create_publisher(JointState, topics.TORQUE_CMD, qos_for(topics.TORQUE_CMD))

    def on_joints(msg):
        stamp = messages.stamp_ns(msg.header.stamp)
        joints[stamp] = list(msg.effort)
        good = cdr.joint_state(stamp, JOINT_NAMES, effort=GOOD)
        if (stamp // 2_000_000) % 4 == 1:
            pub.publish(good[:-8])  # the last effort value missing (DDS pads odd lengths to 4)
        pub.publish(good)

    node.create_subscription(JointState, topics.JOINT_STATES, on_joints, qos_for(topics.JOINT_STATES))
    node.create_subscription(DiagnosticArray, topics.DIAGNOSTICS,
                             lambda m: diags.extend(s for s in m.status if s.name == "arm_sim"),
                             qos_for(topics.DIAGNOSTICS))
    sim = launch.start("arm_sim", "-p", f"duration:={STEPS * 0.002}", "-p", "environment.x_e:=0.9",
                       "-p", "wait_for_matches:=['/joint_torque_cmd=1', '/joint_states=1', '/diagnostics=1']")
    deadline = time.monotonic() + 60.0
    while sim.poll() is None or not any(dict((kv.key, kv.value) for kv in s.values)["step"] == str(STEPS)
                                        for s in diags):
        assert time.monotonic() < deadline, "arm_sim did not finish"
        executor.spin_once(timeout_sec=0.02)
    assert sim.poll() == 0, sim.stderr_tail()
    unreadable = len([k for k in range(STEPS) if k % 4 == 1])
    final = dict((kv.key, kv.value) for kv in diags[-1].values)
    assert final["refused_commands"] == str(unreadable) and final["missed_commands"] == "0", final
    assert any("unreadable command" in s.message and "JointState" in s.message for s in diags), \
        [s.message for s in diags]
    for k in range(1, STEPS):  # every step applied the good command that followed the bad bytes
        assert joints[k * 2_000_000] == GOOD, (k, joints[k * 2_000_000])


def test_unreadable_wrench_is_counted_as_dropped():
    stage = ImpedanceStage(ControllerParams())
    stage.step(0.002, 1.0, 0.002)
    stage.drop("unreadable wrench: geometry_msgs/msg/WrenchStamped: 20 bytes end inside a field at offset 24")
    assert stage.dropped == 1
    level, text = stage.status(0.004)
    assert level == safety.WARN and "unreadable wrench" in text, (level, text)
