"""The vuf verbs on our running graph: param set/get on /impedance_controller changes d in
/impedance/state from the next step; echo of /ft_sensor/wrench parses back to the published
values; hz of /joint_states reports on the real-time graph."""
import os
import re
import subprocess
import sys
import time
from pathlib import Path

import yaml
from geometry_msgs.msg import WrenchStamped
from rcl_interfaces.msg import ParameterEvent
from rclpy.qos import qos_profile_parameter_events
from std_msgs.msg import Float64MultiArray

from vuf_msgs_py import cdr, messages, state_layout, topics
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


class _Decoded(list):
    """A probe subscription's messages, taken as CDR bytes and decoded when the test reads them.
    Why: rclpy's own deserialisation of a labelled Float64MultiArray costs the probe more than the
    graph's step beside busy loops, and the EventsExecutor queues an event per message without
    bound, so a probe that falls behind answers ever later (a parameter event and the echoed
    sample waited behind ~20 s of backlog in two loaded runs)."""

    def __init__(self, decode):
        super().__init__()
        self.raw, self._decode = [], decode

    def take(self, data: bytes) -> None:
        self.raw.append(data)

    def update(self) -> "_Decoded":
        self.extend(self._decode(d) for d in self.raw[len(self):])
        return self


def test_param_set_get_and_echo_on_the_graph(launch, ros_probe):
    _context, node, executor = ros_probe
    state_list, wrench_list = _Decoded(state_layout.from_cdr), _Decoded(cdr.read_wrench_stamped)
    node.create_subscription(Float64MultiArray, topics.IMPEDANCE_STATE, state_list.take,
                             qos_for(topics.IMPEDANCE_STATE), raw=True)
    node.create_subscription(WrenchStamped, topics.WRENCH, wrench_list.take, qos_for(topics.WRENCH), raw=True)
    states = state_list  # read through update() wherever the test looks at them
    events, seen = [], []  # the controller's own record of the change, stamped with its sim-time clock
    node.create_subscription(ParameterEvent, "/parameter_events",
                             lambda m: seen.append(m.node) or (events.append(m) if m.node == "/impedance_controller" and any(
                                 p.name == "d" for p in m.changed_parameters) else None),
                             qos_profile_parameter_events)
    arm_sim = _graph(launch)
    _spin_until(executor, lambda: len(state_list.raw) > 20, 60.0, "controller states")

    result = _vuf("param", "set", "/impedance_controller", "d", "60", executor=executor, timeout=180)
    assert result.returncode == 0 and "Set parameter successful" in result.stdout, result
    try:
        _spin_until(executor, lambda: events, 60.0, "the parameter event of the change")
    except AssertionError as failed:  # it failed once beside two busy loops: say what did arrive
        applied = [s["t"] for s in state_list.update() if s["d"] == 60.0][:1]
        raise AssertionError(f"{failed}: {len(seen)} parameter events from {sorted(set(seen))}; {len(states)} "
                             f"states up to t = {states[-1]['t']}, d = 60 from t = {applied}; set: {result}") from None
    at_set = messages.stamp_ns(events[0].stamp) * 1e-9
    _spin_until(executor, lambda: state_list.update()[-1]["t"] > at_set + 20 * STEP, 60.0, "states after the change")
    first_new = next((s["t"] for s in states if s["d"] == 60.0), None)
    assert first_new is not None, sorted({(s["d"], s["strategy_id"]) for s in states})
    assert all(s["d"] == 40.0 for s in states if s["t"] < first_new)
    assert all(s["d"] == 60.0 for s in states if s["t"] >= first_new)
    # from the next step on: the first sample after the set (its clock may lag the wrench by one)
    assert first_new <= at_set + 2 * STEP + 1e-12, (first_new, at_set)

    got = _vuf("param", "get", "/impedance_controller", "d", executor=executor, timeout=180)
    assert got.returncode == 0 and got.stdout.strip() == "Double value is: 60.0", got

    refused = _vuf("param", "set", "/impedance_controller", "d", "-3.0", executor=executor, timeout=180)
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
    step_ns = int(STEP * 1e9)
    # a later sample at the probe means the echoed one was delivered or dropped (in-order per writer);
    # waiting for 100 more steps could outlast a graph near the end of its run on a loaded machine
    wrenches = {}

    def arrived() -> bool:
        wrenches.update((w.t_ns, w) for w in wrench_list.update()[len(wrenches):])
        return stamp in wrenches or max(wrenches) > stamp
    try:
        _spin_until(executor, arrived, 120.0, "the echoed sample, or later ones, at the probe")
    except AssertionError as failed:  # say what the graph was doing (it failed once beside busy loops)
        raise AssertionError(f"{failed}: echoed stamp {stamp}, probe has {len(wrenches)} samples up to "
                             f"{max(wrenches)}; arm_sim exit code {arm_sim.poll()}, log tail:\n"
                             f"{arm_sim.stderr_tail(20)}") from None
    assert doc["header"]["frame_id"] == "base_link" and stamp % step_ns == 0, doc["header"]
    if stamp not in wrenches:
        # our probe's keep-last reader dropped it on a loaded machine (it did under two busy loops);
        # the echo is still one of the graph's steps, between samples the probe has
        assert min(wrenches) <= stamp <= max(wrenches), (stamp, min(wrenches), max(wrenches))
        return
    published = wrenches[stamp]
    assert published.frame_id == "base_link"
    for i, axis in enumerate("xyz"):
        assert doc["wrench"]["force"][axis] == published.values[i]
        assert doc["wrench"]["torque"][axis] == published.values[3 + i]


def test_hz_of_joint_states_in_realtime_mode(launch):
    """hz reads our real-time graph's /joint_states: reports with a full 500-message window and a
    mean period within its min and max gap. Whether a machine keeps the 500 Hz is measured in
    bench/bench_realtime.py (a loaded machine does not, and arm_sim reports it), not asserted."""
    _graph(launch, "-p", "mode:=realtime", "-p", "dt:=0.002")
    hz = subprocess.Popen([VUF, "topic", "hz", topics.JOINT_STATES, "--window", "500"], stdout=subprocess.PIPE,
                          stderr=subprocess.PIPE, text=True, env=dict(os.environ))
    try:
        rates, deadline = [], time.monotonic() + 240.0
        while len(rates) < 4 and time.monotonic() < deadline:
            line = hz.stdout.readline()
            match = re.match(r"average rate: ([0-9.]+)", line.strip())
            if match:
                gaps = re.match(r"min: ([0-9.]+)s max: ([0-9.]+)s std dev: [0-9.]+s window: ([0-9]+)",
                                hz.stdout.readline().strip())
                assert gaps, "hz printed no min/max/window line"
                rates.append((float(match.group(1)), float(gaps.group(1)), float(gaps.group(2)), int(gaps.group(3))))
    finally:
        hz.send_signal(2)
        try:
            hz.communicate(timeout=10)
        except subprocess.TimeoutExpired:
            hz.kill()
            hz.communicate()
            raise AssertionError("vuf topic hz did not stop within 10 s of SIGINT")
    assert len(rates) >= 4, rates
    assert rates[-1][3] == 500, rates  # the window filled: the graph publishes on
    for rate, lo, hi, _n in rates:
        assert rate > 0.0 and lo - 5e-4 <= 1.0 / rate <= hi + 5e-4, rates
