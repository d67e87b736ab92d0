"""`vuf param list|get|set|describe|dump|load` against a real node (tests/support/param_node.py)
whose parameters come from a dataclass through vuf_msgs_py.params.ParameterBinding."""
import os
import subprocess
import sys
from pathlib import Path

import yaml

from vuf_bringup.process import wait_until
from vuf_msgs_py.params import specs

SUPPORT = Path(__file__).resolve().parents[1] / "support"
PARAM_NODE = SUPPORT / "param_node.py"
VUF = str(Path(sys.executable).with_name("vuf"))
sys.path.insert(0, str(SUPPORT))
import param_node  # noqa: E402  (the node's own parameter dataclass)

SPECS = {s.name: s for s in specs("talker", param_node.TalkerParams())}


def run_vuf(*args: str, timeout: float = 20.0) -> subprocess.CompletedProcess:
    return subprocess.run([VUF, *args], env=dict(os.environ), capture_output=True, text=True,
                          timeout=timeout)


def run_vuf_together(*commands: tuple, timeout: float = 20.0) -> list:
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


def start_node(launch, *ros_args: str):
    return launch.start("param_node", *ros_args, cmd=[sys.executable, str(PARAM_NODE)])


def test_list_and_describe_show_the_dataclass_declarations(launch):
    start_node(launch)
    out, described = run_vuf_together(
        ("param", "list", "/param_node"),
        ("param", "describe", "/param_node", "talker.gain", "talker.rate_hz"))
    assert out.returncode == 0, out.stderr
    listed = [line.strip() for line in out.stdout.splitlines()]
    assert all(line.startswith("  ") for line in out.stdout.splitlines())
    assert set(SPECS) <= set(listed) and "use_sim_time" in listed and listed == sorted(listed)
    lo, hi = SPECS["talker.gain"].range
    assert described.stdout.splitlines()[:6] == [
        "Parameter name: talker.gain", "  Type: double",
        f"  Description: {SPECS['talker.gain'].description} [{SPECS['talker.gain'].unit}]",
        "  Constraints:", f"    Min value: {lo}", f"    Max value: {hi}"]
    assert "    Read only: true" in described.stdout.split("Parameter name: talker.rate_hz")[1]


def test_set_get_round_trip_for_each_type(launch):
    start_node(launch)
    cases = [("talker.gain", "42.5", "Double value is: 42.5"),
             ("talker.label", "incline", "String value is: incline"),
             ("talker.weights", "[0.5, 1.5]", "Double values are: array('d', [0.5, 1.5])")]
    for (name, _text, _expected), out in zip(cases, run_vuf_together(
            *[("param", "set", "/param_node", name, text) for name, text, _ in cases])):
        assert (out.returncode, out.stdout) == (0, "Set parameter successful\n"), (name, out.stderr)
    # relative node names work too
    for (name, _text, expected), out in zip(cases, run_vuf_together(
            *[("param", "get", "param_node", name) for name, _, _ in cases])):
        assert out.stdout == expected + "\n", (name, out.stderr)


def _reason_from_node(probe, name: str, value: float) -> str:
    """Ask the node directly (our own service call) why it refuses `value`."""
    from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
    from rcl_interfaces.srv import SetParameters

    _context, node, executor = probe
    client = node.create_client(SetParameters, "/param_node/set_parameters")
    request = SetParameters.Request(parameters=[Parameter(name=name, value=ParameterValue(
        type=ParameterType.PARAMETER_DOUBLE, double_value=value))])
    wait_until(client.service_is_ready, 10.0, lambda: executor.spin_once(timeout_sec=0.05),
               "the set_parameters service")
    future = client.call_async(request)
    wait_until(future.done, 10.0, lambda: executor.spin_once(timeout_sec=0.05), "its response")
    (result,) = future.result().results
    assert not result.successful
    return result.reason


def test_out_of_range_set_is_refused_with_the_nodes_reason(launch, ros_probe):
    start_node(launch)
    out = run_vuf("param", "set", "/param_node", "talker.gain", "1000.0")
    assert out.returncode == 1 and out.stdout == ""
    reason = _reason_from_node(ros_probe, "talker.gain", 1000.0)
    assert "1000.0" in reason
    assert out.stderr == f"Setting parameter failed: {reason}\n"
    out = run_vuf("param", "get", "/param_node", "talker.gain")
    assert out.stdout == f"Double value is: {SPECS['talker.gain'].default}\n"  # old value kept


def test_unknown_node_is_reported(ros_domain):
    out = run_vuf("param", "get", "/no_such_node", "x", "--timeout", "1")
    assert out.returncode == 1
    assert out.stderr.startswith("Node not found: node /no_such_node is not in the graph")
    assert f"ROS_DOMAIN_ID {ros_domain}" in out.stderr


def test_dump_is_a_params_file_a_new_process_starts_with(launch, ros_probe, tmp_path):
    first = start_node(launch, "-p", "talker.rate_hz:=20.0", "-p", "talker.gain:=12.25",
                       "-p", "talker.label:=sine", "-p", "talker.enabled:=false")
    out = run_vuf("param", "dump", "/param_node", "--output-dir", str(tmp_path))
    assert out.returncode == 0, out.stderr
    path = Path(out.stdout.strip())
    assert path == tmp_path / "param_node.yaml"
    dumped = yaml.safe_load(path.read_text())
    talker = dumped["/param_node"]["ros__parameters"]["talker"]
    assert talker == {"rate_hz": 20.0, "gain": 12.25, "count": 3, "label": "sine",
                      "weights": [1.0, 2.0, 3.0], "enabled": False}

    first.stop()
    _context, probe, executor = ros_probe
    wait_until(lambda: "param_node" not in [n for n, _ in probe.get_node_names_and_namespaces()],
               10.0, lambda: executor.spin_once(timeout_sec=0.05), "the first param_node to leave")
    start_node(launch, "--params-file", str(path))
    out = run_vuf("param", "dump", "/param_node")
    assert out.returncode == 0, out.stderr
    assert yaml.safe_load(out.stdout) == dumped


def test_load_applies_a_file_and_reports_refusals(launch, tmp_path):
    start_node(launch)
    path = tmp_path / "gains.yaml"
    path.write_text("/param_node:\n  ros__parameters:\n"
                    "    talker.gain: 33.0\n    talker:\n      count: 9\n      rate_hz: 5.0\n")
    out = run_vuf("param", "load", "/param_node", str(path))
    assert out.returncode == 1  # rate_hz is read only
    assert out.stdout.splitlines() == ["Set parameter talker.gain successful",
                                       "Set parameter talker.count successful"]
    assert out.stderr.startswith("Set parameter talker.rate_hz failed: ")
    dumped = yaml.safe_load(run_vuf("param", "dump", "/param_node").stdout)
    talker = dumped["/param_node"]["ros__parameters"]["talker"]
    assert (talker["gain"], talker["count"], talker["rate_hz"]) == (33.0, 9, SPECS["talker.rate_hz"].default)
