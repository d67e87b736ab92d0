"""Lockstep on the real arm_sim node: the state of step k+1 is published only after the torque
stamped t_k has arrived; a withheld command is a counted miss and the sim goes on with the
last torque."""
import time

from diagnostic_msgs.msg import DiagnosticArray
from sensor_msgs.msg import JointState

from vuf_description.model import JOINT_NAMES
from vuf_msgs_py import messages, topics
from vuf_msgs_py.qos import qos_for

PERIOD_NS = 2_000_000
# The probe holds each answer 0.1 s, after receiving the state as late as a loaded machine makes
# it: a timeout close to the hold would count misses the test did not make.
TIMEOUT_S = 1.0


def _spin_until(executor, predicate, timeout, what):
    deadline = time.monotonic() + timeout
    while not predicate():
        assert time.monotonic() < deadline, f"timed out waiting for {what}"
        executor.spin_once(timeout_sec=0.01)


def test_lockstep_waits_for_each_torque(launch, ros_probe):
    _context, node, executor = ros_probe
    states, diags = [], []
    node.create_subscription(JointState, topics.JOINT_STATES, states.append, qos_for(topics.JOINT_STATES))
    node.create_subscription(DiagnosticArray, topics.DIAGNOSTICS, diags.append, qos_for(topics.DIAGNOSTICS))
    torque = node.create_publisher(JointState, topics.TORQUE_CMD, qos_for(topics.TORQUE_CMD))
    launch.start("arm_sim", "-p", f"lockstep_timeout:={TIMEOUT_S}",
                 "-p", "wait_for_matches:=['/joint_torque_cmd=1', '/joint_states=1', '/diagnostics=1']")
    _spin_until(executor, lambda: len(states) >= 1, 20.0, "the first state")
    tau = [1.0, -2.0, 0.5, 0.1, -0.1, 0.05]
    for k in range(5):
        assert messages.stamp_ns(states[-1].header.stamp) == k * PERIOD_NS
        # no further state while we hold the answer back (well under the command timeout)
        hold_until = time.monotonic() + 0.1
        while time.monotonic() < hold_until:
            executor.spin_once(timeout_sec=0.01)
        assert len(states) == k + 1, f"step {k + 1} was published before its torque arrived"
        torque.publish(messages.joint_state(k * PERIOD_NS, JOINT_NAMES, effort=tau))
        _spin_until(executor, lambda: len(states) == k + 2, 10.0, f"state {k + 1}")
        assert list(states[-1].effort) == tau  # the applied torque is reported with the state
    # withhold the command of step 5: after lockstep_timeout the sim counts a miss and goes on
    # holding the last torque
    withheld_at = time.monotonic()
    _spin_until(executor, lambda: len(states) == 7, 10.0, "the step after a missed command")
    assert time.monotonic() - withheld_at >= TIMEOUT_S * 0.9
    assert messages.stamp_ns(states[-1].header.stamp) == 6 * PERIOD_NS
    assert list(states[-1].effort) == tau

    def missed() -> int:
        for d in reversed(diags):
            values = {kv.key: kv.value for kv in d.status[0].values}
            if "missed_commands" in values:
                return int(values["missed_commands"])
        return -1

    # the miss count reaches /diagnostics (periodic report): answer steps until it comes
    k = 6
    deadline = time.monotonic() + 60.0
    while missed() < 1:
        assert time.monotonic() < deadline, "no diagnostics with the missed command"
        torque.publish(messages.joint_state(k * PERIOD_NS, JOINT_NAMES, effort=tau))
        _spin_until(executor, lambda: len(states) == k + 2, 10.0, f"state {k + 1}")
        k += 1
    assert missed() == 1
