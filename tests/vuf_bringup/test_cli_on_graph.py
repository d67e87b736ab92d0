"""The vuf verbs on our running graph: param set/get on /impedance_controller changes d in
/impedance/state from the next step; echo of /ft_sensor/wrench parses back to the published
values; hz of /joint_states reads 500 Hz +- 5 % in real-time mode."""
import os
import re
import subprocess
import sys
import time
from pathlib import Path

import yaml
from geometry_msgs.msg import WrenchStamped
from std_msgs.msg import Float64MultiArray

from vuf_msgs_py import messages, state_layout, topics
from vuf_msgs_py.qos import qos_for

VUF = str(Path(sys.executable).with_name("vuf"))
STEP = 0.002


def _vuf(*args, executor=None, timeout=60):
    """Run a vuf verb; keep the probe's executor spinning meanwhile (the graph does not wait)."""
    proc = subprocess.Popen([VUF, *args], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env=dict(os.environ))
    deadline = time.monotonic() + timeout
    while executor is not None and proc.poll() is None and time.monotonic() < deadline:
        executor.spin_once(timeout_sec=0.02)
    out, err = proc.communicate(timeout=max(1.0, deadline - time.monotonic()))
    return subprocess.CompletedProcess(proc.args, proc.returncode, out, err)


def _spin_until(executor, predicate, timeout, what):
    deadline = time.monotonic() + timeout
    while not predicate():
        assert time.monotonic() < deadline, f"timed out waiting for {what}"
        executor.spin_once(timeout_sec=0.02)


def _graph(launch, *arm_args):
    launch.start("impedance_controller", "-p", "use_sim_time:=true", "-p", "strategy:=constant")
    launch.start("ik_pid", "-p", "use_sim_time:=true")
    return launch.start("arm_sim", *arm_args)


def test_param_set_get_and_echo_on_the_graph(launch, ros_probe):
    _context, node, executor = ros_probe
    states, wrenches = [], {}
    node.create_subscription(Float64MultiArray, topics.IMPEDANCE_STATE,
                             lambda m: states.append(state_layout.from_message(m)), qos_for(topics.IMPEDANCE_STATE))
    node.create_subscription(WrenchStamped, topics.WRENCH,
                             lambda m: wrenches.__setitem__(messages.stamp_ns(m.header.stamp), m), qos_for(topics.WRENCH))
    _graph(launch)
    _spin_until(executor, lambda: len(states) > 20, 30.0, "controller states")

    result = _vuf("param", "set", "/impedance_controller", "d", "60", executor=executor)
    assert result.returncode == 0 and "Set parameter successful" in result.stdout, result
    at_reply = states[-1]["t"]
    _spin_until(executor, lambda: states[-1]["t"] > at_reply + 20 * STEP, 30.0, "states after the change")
    first_new = next((s["t"] for s in states if s["d"] == 60.0), None)
    assert first_new is not None, sorted({(s["d"], s["strategy_id"]) for s in states})
    assert all(s["d"] == 40.0 for s in states if s["t"] < first_new)
    assert all(s["d"] == 60.0 for s in states if s["t"] >= first_new)
    assert first_new <= at_reply + 2 * STEP + 1e-12

    got = _vuf("param", "get", "/impedance_controller", "d", executor=executor)
    assert got.returncode == 0 and got.stdout.strip() == "Double value is: 60.0", got

    refused = _vuf("param", "set", "/impedance_controller", "d", "-3.0", executor=executor)
    assert refused.returncode != 0
    assert "Setting parameter failed" in refused.stdout + refused.stderr
    assert re.search(r"d.*(range|-3)", refused.stdout + refused.stderr), refused

    echo = subprocess.Popen([VUF, "topic", "echo", topics.WRENCH, "--once"], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, env=dict(os.environ))
    while echo.poll() is None:  # keep our probe's executor going while the graph runs
        executor.spin_once(timeout_sec=0.02)
    out, err = echo.communicate()
    assert echo.returncode == 0, err
    doc = yaml.safe_load(out.split("---")[0])
    stamp = doc["header"]["stamp"]["sec"] * 1_000_000_000 + doc["header"]["stamp"]["nanosec"]
    _spin_until(executor, lambda: stamp in wrenches, 10.0, "the echoed sample at the probe")
    published = wrenches[stamp]
    assert doc["header"]["frame_id"] == published.header.frame_id == "base_link"
    for axis in "xyz":
        assert doc["wrench"]["force"][axis] == getattr(published.wrench.force, axis)
        assert doc["wrench"]["torque"][axis] == getattr(published.wrench.torque, axis)


def test_hz_of_joint_states_in_realtime_mode(launch):
    """The published rate is 1/dt: real-time mode makes up late ticks, so a scheduler stall of
    the loaded machine delays steps but loses none. A 2500-message (5 s) window averages over
    such stalls the way a user reads hz; a 1 s window read 443 then 517 Hz around one."""
    _graph(launch, "-p", "mode:=realtime", "-p", "dt:=0.002")
    hz = subprocess.Popen([VUF, "topic", "hz", topics.JOINT_STATES, "--window", "2500"], stdout=subprocess.PIPE,
                          stderr=subprocess.PIPE, text=True, env=dict(os.environ))
    try:
        rates, deadline = [], time.monotonic() + 60.0
        while len(rates) < 6 and time.monotonic() < deadline:
            line = hz.stdout.readline()
            match = re.match(r"average rate: ([0-9.]+)", line.strip())
            if match:
                rates.append(float(match.group(1)))
    finally:
        hz.send_signal(2)
        try:
            hz.communicate(timeout=10)
        except subprocess.TimeoutExpired:
            hz.kill()
            hz.communicate()
            raise AssertionError("vuf topic hz did not stop within 10 s of SIGINT")
    assert len(rates) >= 6, rates
    # the first reports may include discovery and cover few messages; the later ones >= 1500
    for rate in rates[3:]:
        assert abs(rate - 500.0) <= 25.0, rates
