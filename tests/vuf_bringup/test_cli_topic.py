"""`vuf topic list|echo|hz` against a real talker process (tests/support/param_node.py)."""
import os
import re
import subprocess
import sys
import time
from pathlib import Path

import pytest

import yaml

from vuf_bringup.commands.topic import RateMeter, hz_text
from vuf_bringup.msg_yaml import message_to_yaml
from vuf_bringup.process import NodeProcess, isolated_env

SUPPORT = Path(__file__).resolve().parents[1] / "support"
PARAM_NODE = SUPPORT / "param_node.py"
VUF = str(Path(sys.executable).with_name("vuf"))
sys.path.insert(0, str(SUPPORT))
import param_node  # noqa: E402  (the talker's own constants: joints, description)


def run_vuf(*args: str, timeout: float = 120.0) -> subprocess.CompletedProcess:
    return subprocess.run([VUF, *args], env=dict(os.environ), capture_output=True, text=True,
                          timeout=timeout)


def run_vuf_together(*commands: tuple, timeout: float = 120.0) -> list:
    """Run independent vuf commands at once: each waits 0-3 s for discovery, so overlap them."""
    procs = [subprocess.Popen([VUF, *args], env=dict(os.environ), stdout=subprocess.PIPE,
                              stderr=subprocess.PIPE, text=True) for args in commands]
    results = []
    try:
        for args, proc in zip(commands, procs):
            out, err = proc.communicate(timeout=timeout)
            results.append(subprocess.CompletedProcess([VUF, *args], proc.returncode, out, err))
    finally:
        for proc in procs:
            if proc.poll() is None:
                proc.kill()
                proc.wait()
    return results


def start_talker(launch, *ros_args: str):
    return launch.start("param_node", *ros_args, cmd=[sys.executable, str(PARAM_NODE)])


def documents(stdout: str) -> list:
    """The YAML documents of `ros2 topic echo` output (each message ends with a '---' line).
    An echo started before the graph has discovered the publisher first prints ros2cli's
    'WARNING: topic [...] does not appear to be published yet' line (loaded machines), then waits."""
    assert stdout.endswith("---\n"), stdout
    lines = stdout.splitlines(keepends=True)
    if lines and re.fullmatch(r"WARNING: topic \[\S+\] does not appear to be published yet\n", lines[0]):
        stdout = "".join(lines[1:])
    return [yaml.safe_load(doc) for doc in stdout.split("---\n")[:-1]]


# --- pure parts: no processes -------------------------------------------------------------

def test_rate_meter_reports_closed_form_rate_once_per_second():
    meter = RateMeter(window=1000)
    period = 20_000_000  # 50 Hz, exact
    reports = []
    for i in range(1, 160):
        meter.add(10**12 + i * period)
        r = meter.report()
        if r is not None:
            reports.append((i, r))
    # first report arms the clock, then one per second of message time: at i = 2 + 50k
    assert [i for i, _ in reports] == [52, 102, 152]
    rate, lo, hi, std, n = reports[0][1]
    assert rate == pytest.approx(50.0) and lo == hi == pytest.approx(0.02) and std == 0.0
    assert n == 51
    assert hz_text(reports[0][1]) == ("average rate: 50.000\n\tmin: 0.020s max: 0.020s "
                                      "std dev: 0.00000s window: 51")


def test_rate_meter_window_and_clock_reset():
    meter = RateMeter(window=10)
    for i in range(100):
        meter.add(10**9 + i * 10_000_000)
    assert len(meter.times) == 10
    meter.add(10**8)  # time jumped back (sim restarted): counters reset
    assert meter.times == []


def test_message_to_yaml_is_rosidl_block_style():
    from geometry_msgs.msg import Vector3
    from sensor_msgs.msg import JointState

    assert message_to_yaml(Vector3(x=1.0, y=-2.5, z=1e-5)) == "x: 1.0\ny: -2.5\nz: 1.0e-05\n"
    js = JointState(name=["a", "b"], position=[0.5, 0.25])
    js.header.frame_id = "base_link"
    assert message_to_yaml(js) == (
        "header:\n  stamp:\n    sec: 0\n    nanosec: 0\n  frame_id: base_link\n"
        "name:\n- a\n- b\nposition:\n- 0.5\n- 0.25\nvelocity: []\neffort: []\n")
    assert message_to_yaml(js, truncate_length=1).splitlines()[5:8] == ["name:", "- a", "- '...'"]


# --- real processes -----------------------------------------------------------------------

def test_topic_list_shows_talker_topics_with_types(launch):
    start_talker(launch)
    # the node shows up before its publishers do: wait until the graph has them, and give the
    # CLI's own discovery room on a loaded machine (CI once saw only /rosout after 3.5 s)
    _context, node, executor = launch.probe
    deadline = time.monotonic() + 20.0
    while not all(node.get_publishers_info_by_topic(t) for t in ("/clock", "/ft_sensor/wrench", "/joint_states")):
        assert time.monotonic() < deadline, "the talker's publishers never appeared in the graph"
        executor.spin_once(timeout_sec=0.05)
    out = run_vuf("topic", "list", "-t", "--spin-time", "8")
    assert out.returncode == 0, out.stderr
    lines = out.stdout.splitlines()
    for line in ("/clock [rosgraph_msgs/msg/Clock]",
                 "/ft_sensor/wrench [geometry_msgs/msg/WrenchStamped]",
                 "/joint_states [sensor_msgs/msg/JointState]",
                 "/robot_description [std_msgs/msg/String]"):
        assert line in lines, out.stdout
    assert lines == sorted(lines)


def test_echo_once_prints_yaml_of_the_published_values(launch):
    start_talker(launch)
    wrench, joints, force = run_vuf_together(
        ("topic", "echo", "/ft_sensor/wrench", "--once"),
        ("topic", "echo", "/joint_states", "--once"),
        ("topic", "echo", "/ft_sensor/wrench", "--once", "--field", "wrench.force"))
    assert wrench.returncode == 0, wrench.stderr
    (doc,) = documents(wrench.stdout)
    i = doc["header"]["stamp"]["sec"]
    assert doc["header"] == {"stamp": {"sec": i, "nanosec": 1000 * i}, "frame_id": "base_link"}
    assert doc["wrench"] == {"force": {"x": 0.5 * i, "y": -1.25, "z": 1e-3 * i},
                             "torque": {"x": 0.0, "y": 0.0, "z": 60.0}}

    (doc,) = documents(joints.stdout)
    i = doc["header"]["stamp"]["sec"]
    assert doc["name"] == list(param_node.JOINTS)
    assert doc["position"] == [0.1 * k + 1e-3 * i for k in range(1, 7)]
    assert doc["velocity"] == [1.0, 2.0, 3.0, 0.0, 0.0, 0.0] and doc["effort"] == []

    (doc,) = documents(force.stdout)
    assert set(doc) == {"x", "y", "z"} and doc["y"] == -1.25 and doc["z"] == 1e-3 * (doc["x"] / 0.5)


def test_echo_adapts_qos_to_best_effort_clock_and_latched_description(launch):
    start_talker(launch)
    # /robot_description was published once, before this subscriber existed: only a
    # transient-local subscription gets it; /clock is best effort: a reliable one never matches.
    description, clock = run_vuf_together(("topic", "echo", "/robot_description", "--once"),
                                          ("topic", "echo", "/clock", "--once"))
    assert description.returncode == 0, description.stderr
    assert documents(description.stdout) == [{"data": param_node.DESCRIPTION}]
    (doc,) = documents(clock.stdout)
    assert doc["clock"]["nanosec"] == 1000 * doc["clock"]["sec"]


def test_echo_bad_field_and_missing_topic_fail_with_reasons(launch):
    start_talker(launch)
    bad_field, missing = run_vuf_together(
        ("topic", "echo", "/joint_states", "--once", "--field", "positon"),
        ("topic", "echo", "/not_published", "--timeout", "1"))
    assert bad_field.returncode == 1
    assert "Invalid field 'positon'" in bad_field.stderr and "'position'" in bad_field.stderr
    assert missing.returncode == 1
    assert "WARNING: topic [/not_published] does not appear to be published yet" in missing.stdout
    assert missing.stderr.strip() == "Could not determine the type for the passed topic"


def _hz_reports(path: Path, count: int, proc: NodeProcess, timeout: float) -> list:
    """Parse (rate, min, max, window) of the first `count` complete reports hz wrote to `path`."""
    deadline = time.monotonic() + timeout
    while True:
        lines = path.read_text().splitlines()
        pairs = [(float(a.split(": ")[1]), float(b.split("min: ")[1].split("s")[0]),
                  float(b.split("max: ")[1].split("s")[0]), int(b.rsplit("window: ", 1)[1]))
                 for a, b in zip(lines, lines[1:]) if a.startswith("average rate: ") and "window: " in b]
        if len(pairs) >= count:
            return pairs
        assert proc.poll() is None, f"hz exited early: {proc.stderr_tail()}"
        assert time.monotonic() < deadline, f"hz printed only {lines}"
        time.sleep(0.05)  # polling a file another process writes; the deadline bounds it


def test_hz_reports_talker_rate(launch, ros_domain, tmp_path):
    """hz reports once a second over its window, a mean period between its min and max gap. Its
    arithmetic is checked in closed form above (RateMeter); how close a loaded machine's talker
    comes to 100 Hz is the machine's business, not an assertion here."""
    rate_hz = 100.0
    start_talker(launch, "-p", f"talker.rate_hz:={rate_hz}")
    out_path = tmp_path / "hz.out"
    hz = NodeProcess("vuf_hz", [VUF, "topic", "hz", "/ft_sensor/wrench", "--window", "50"],
                     isolated_env(ros_domain), stdout_path=str(out_path))
    launch.processes.append(hz)  # the fixture stops it whatever happens
    reports = _hz_reports(out_path, 3, hz, timeout=120.0)
    for rate, lo, hi, window in reports[1:]:  # the first may not have a full window yet
        assert window == 50
        assert rate > 0.0 and lo - 5e-4 <= 1.0 / rate <= hi + 5e-4, (rate, lo, hi)
    result = hz.stop()
    assert result.signal_used == "SIGINT", result
