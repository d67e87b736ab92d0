"""The real arm_sim node in real-time mode with the test playing ik_pid: a torque stream that
stops engages the protective stop (the arm braked, reported at level ERROR with the reason),
the stop holds while commands come back, and only ~/reset resumes them (issue 17)."""
import time

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray
from sensor_msgs.msg import JointState
from std_srvs.srv import Trigger

from vuf_arm_sim.dynamics import ArmDynamics
from vuf_description.model import JOINT_NAMES
from vuf_msgs_py import messages, topics
from vuf_msgs_py.qos import qos_for

# The test answers from Python beside a loaded machine: 0.5 s is a gap it never leaves by accident
# (0.02 s it did, under two busy loops); the default 10 ms is the driver's, measured in bench/.
TIMEOUT_S = 0.5


def _spin_until(executor, predicate, timeout, what):
    deadline = time.monotonic() + timeout
    while not predicate():
        assert time.monotonic() < deadline, f"timed out waiting for {what}"
        executor.spin_once(timeout_sec=0.01)


def test_stopped_torque_stream_brakes_until_reset(launch, ros_probe):
    _context, node, executor = ros_probe
    dyn = ArmDynamics()
    states, reports = [], []
    answering = [True]
    pub = node.create_publisher(JointState, topics.TORQUE_CMD, qos_for(topics.TORQUE_CMD))

    def hold(msg):  # ik_pid's part: gravity hold, offset by a marker so applied torques are ours
        states.append(msg)
        if answering[0]:
            tau = dyn.gravity(np.array(msg.position)) + 0.01
            pub.publish(messages.joint_state(messages.stamp_ns(msg.header.stamp), JOINT_NAMES, effort=tau.tolist()))

    node.create_subscription(JointState, topics.JOINT_STATES, hold, qos_for(topics.JOINT_STATES))
    node.create_subscription(DiagnosticArray, topics.DIAGNOSTICS,
                             lambda m: reports.extend(s for s in m.status if s.name == "arm_sim"),
                             qos_for(topics.DIAGNOSTICS))
    launch.start("arm_sim", "-p", "mode:=realtime", "-p", f"command_timeout:={TIMEOUT_S}",
                 "-p", "environment.x_e:=0.9",
                 "-p", "wait_for_matches:=['/joint_torque_cmd=1', '/joint_states=1', '/diagnostics=1']")
    reset = node.create_client(Trigger, "/arm_sim/reset")

    def values(status):
        return {kv.key: kv.value for kv in status.values}

    def stops():  # protective stops counted so far, by arm_sim's own reports
        return max((int(values(r)["protective_stops"]) for r in reports), default=0)

    def stopped():
        return bool(reports) and reports[-1].level == bytes([2])

    def ours(msg):  # the applied torque is a command (gravity + marker), not the brake (gravity)
        return np.allclose(np.array(msg.effort) - dyn.gravity(np.array(msg.position)), 0.01, atol=3e-3)

    # A machine that cannot keep up may stop the arm before we do: reset until it runs on ours.
    def running_on_ours():
        if stopped() and len(states) > 10:
            assert _call(executor, reset).success
            n = len(reports)
            _spin_until(executor, lambda: len(reports) > n, 30.0, "arm_sim's report of the reset")
        return len(states) > 20 and all(ours(m) for m in states[-5:])

    _spin_until(executor, running_on_ours, 120.0, "arm_sim stepping on our torques")
    before = stops()
    answering[0] = False
    _spin_until(executor, lambda: stops() > before, 30.0, "the protective stop after the torques stopped")
    status = next(r for r in reports if r.level == bytes([2]) and int(values(r)["protective_stops"]) > before)
    assert "command timeout" in status.message and "~/reset" in status.message, status.message
    v = values(status)
    assert int(v["protective_stops"]) >= 1 and v["protective_stop"].startswith("command timeout")
    age_ms = float(v["protective_stop"].split("for ")[1].split(" ms")[0])
    assert age_ms >= TIMEOUT_S * 1e3  # engaged only after command_timeout without a command

    # braked: the joints come to rest and stay; commands coming back change nothing
    answering[0] = True
    n = len(states)
    _spin_until(executor, lambda: len(states) > n + 100, 30.0, "100 braked states")
    assert not any(ours(m) for m in states[n:]), "a command was applied while stopped"
    assert np.max(np.abs(states[-1].velocity)) < 1e-3
    assert values(reports[-1])["protective_stop"] != ""

    # ~/reset: the commands apply again
    response = _call(executor, reset)
    assert response.success, response.message
    n = len(states)
    _spin_until(executor, lambda: len(states) > n + 20 and all(ours(m) for m in states[-5:]), 120.0,
                "our torques applied after ~/reset")


def _call(executor, client):
    assert client.wait_for_service(timeout_sec=30.0), "no /arm_sim/reset service"
    future = client.call_async(Trigger.Request())
    deadline = time.monotonic() + 30.0
    while not future.done():
        assert time.monotonic() < deadline, "~/reset did not answer"
        executor.spin_once(timeout_sec=0.01)
    return future.result()
