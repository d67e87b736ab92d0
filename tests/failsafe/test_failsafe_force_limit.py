"""The real graph in lockstep (arm_sim, impedance_controller, ik_pid): a contact force above
f_max latches a fault at that very sample, Δx retracts along −x at retract_speed (sim time)
until the tool is off the surface, /diagnostics says FAULT; the fault stays latched with the
force gone, and through every parameter change (f_max, then d: issue 16), until ~/reset
(std_srvs/Trigger, called with `vuf service call`) clears it; the controller then presses again.
Latching and clearing are in the node's log (ERROR, INFO) with the reason."""
import math
import os
import subprocess
import sys
import time
from pathlib import Path

from diagnostic_msgs.msg import DiagnosticArray
from rclpy.parameter import Parameter
from rclpy.parameter_client import AsyncParameterClient
from std_msgs.msg import Float64MultiArray

from vuf_msgs_py import messages, state_layout, topics
from vuf_msgs_py.qos import qos_for

F_MAX = 3.0  # N, below f_r = 5 N: the first approach trips it
VUF = str(Path(sys.executable).with_name("vuf"))
SPEED, DISTANCE = 0.05, 0.02  # retract_speed, retract_distance defaults
CONTACT = 0.05  # N, controller contact_force default


def _spin_until(executor, predicate, timeout, what):
    deadline = time.monotonic() + timeout
    while not predicate():
        assert time.monotonic() < deadline, f"timed out waiting for {what}"
        executor.spin_once(timeout_sec=0.02)


def _call(executor, future, what):
    # a hang guard: a parameter service's answer took longer than 20 s beside two busy loops and
    # another test's graph (load average ~10)
    _spin_until(executor, future.done, 90.0, what)
    return future.result()


def test_force_above_f_max_retracts_and_latches_until_reset(launch, ros_probe):
    _context, node, executor = ros_probe
    states, diags = [], []
    # CDR bytes, read with the nodes' own decoder: rclpy's deserialisation of a labelled state cost
    # the probe more than a graph step beside busy loops, and the EventsExecutor queues an event
    # per message without bound, so the probe fell ever further behind (30 s after a reset)
    node.create_subscription(Float64MultiArray, topics.IMPEDANCE_STATE,
                             lambda data: states.append(state_layout.from_cdr(data)),
                             qos_for(topics.IMPEDANCE_STATE), raw=True)
    node.create_subscription(DiagnosticArray, topics.DIAGNOSTICS,
                             lambda m: diags.extend((messages.seconds(messages.stamp_ns(m.header.stamp)), s)
                                                    for s in m.status if s.name == "impedance_controller"),
                             qos_for(topics.DIAGNOSTICS))
    controller = launch.start("impedance_controller", "-p", "use_sim_time:=true", "-p", "strategy:=constant", "-p", "d:=40.0",
                 "-p", f"f_max:={F_MAX}",
                 "-p", "wait_for_matches:=['/impedance/offset=1', '/impedance/state=1', '/diagnostics=1']")
    launch.start("ik_pid", "-p", "use_sim_time:=true")
    launch.start("arm_sim", "-p", "wait_for_matches:=['/joint_torque_cmd=1', '/ft_sensor/wrench=1', '/ee_pose=1']")
    _spin_until(executor, lambda: any(s["fault"] for s in states), 30.0, "the fault")
    first = next(i for i, s in enumerate(states) if s["fault"])
    t0, x0 = states[first]["t"], states[first - 1]["delta_x"]
    # latched at the first sample above f_max, and not before
    assert states[first]["f"] > F_MAX and all(s["f"] <= F_MAX for s in states[:first])
    _spin_until(executor, lambda: states[-1]["t"] > t0 + 1.0, 30.0, "1 s of sim time after the fault")
    latched = states[first:]
    assert all(s["fault"] == 1.0 for s in latched), "latched: no reset, no release"
    # Δx: the retract ramp in sim time, on past retract_distance while the tool still presses
    for prev, s in zip(latched, latched[1:]):
        assert s["delta_x"] <= prev["delta_x"]
        ramp = x0 - SPEED * (s["t"] - t0)
        assert s["delta_x"] in (ramp, prev["delta_x"], x0 - DISTANCE), (s["t"], s["delta_x"], ramp)
        if s["f"] > CONTACT:
            assert s["delta_x"] == ramp, "retracting while pressing"
    off = next(s for s in latched if s["f"] <= CONTACT)
    assert off["t"] < t0 + 0.5, "the retract takes the tool off the surface"
    assert latched[-1]["f"] <= CONTACT and latched[-1]["delta_x"] <= x0 - DISTANCE
    errors = [(t, s) for t, s in diags if s.level == bytes([2])]
    assert errors and abs(errors[0][0] - t0) < 1e-9, "FAULT reported at the sample that tripped it"
    assert "FAULT latched" in errors[0][1].message and f"f_max {F_MAX:g} N" in errors[0][1].message
    assert len(errors) >= 2, "repeated every 1 s of sim time while latched"

    log = controller.stderr_tail(200)
    assert "[ERROR]" in log and f"force fault latched: force" in log and f"> f_max {F_MAX:g} N" in log, log

    # Live: a bad f_max is refused naming it; a good one is taken; a gain change follows. The
    # fault stays latched through all of them (a change of d cleared it before issue 16).
    params = AsyncParameterClient(node, "impedance_controller")
    _spin_until(executor, params.services_are_ready, 20.0, "parameter services")
    refused = _call(executor, params.set_parameters([Parameter("f_max", value=-1.0)]), "set f_max")
    assert not refused.results[0].successful and "f_max" in refused.results[0].reason
    ok = _call(executor, params.set_parameters([Parameter("f_max", value=20.0)]), "set f_max")
    assert ok.results[0].successful, ok.results[0].reason
    ok = _call(executor, params.set_parameters([Parameter("d", value=61.0)]), "set d")
    assert ok.results[0].successful, ok.results[0].reason
    at_change = states[-1]["t"]
    _spin_until(executor, lambda: states[-1]["t"] > at_change + 0.5, 30.0, "0.5 s of sim time after the changes")
    assert all(s["fault"] == 1.0 for s in states[first:]), "a parameter change cleared the latched fault"
    assert max(s["f"] for s in states if s["t"] > at_change) <= CONTACT, "still retracted"
    assert "the force fault stays latched until ~/reset" in controller.stderr_tail(200)
    env = dict(os.environ)
    reset = subprocess.run([VUF, "service", "call", "/impedance_controller/reset", "std_srvs/srv/Trigger"],
                           env=env, capture_output=True, text=True, timeout=60)
    assert reset.returncode == 0, reset.stderr
    assert "std_srvs.srv.Trigger_Response(success=True, message='fault cleared (was: force " in reset.stdout
    # the probe did not spin while the CLI ran: the first state after the reset is the first unfaulted one
    _spin_until(executor, lambda: states[-1]["fault"] == 0.0, 30.0, "the first state after the reset")
    at_reply = states[-1]["t"] - 0.004
    _spin_until(executor, lambda: states[-1]["t"] > at_reply + 2.0, 30.0, "2 s of sim time after the reset")
    after = [s for s in states if s["t"] > at_reply + 0.004]
    assert all(s["fault"] == 0.0 for s in after)
    assert max(s["f"] for s in after) > F_MAX, "pressing again (f_max is 20 N now)"
    assert abs(after[-1]["f"] - 5.0) < 0.5, after[-1]["f"]
    assert any(s.level == bytes([0]) and s.message.startswith("~/reset: fault cleared") for _t, s in diags)
    log = controller.stderr_tail(400)
    assert "[INFO]" in log and "force fault cleared by ~/reset (was: force" in log, log
    for s in states:
        assert all(math.isfinite(v) for v in s.values())
