"""`vuf node info`, `topic info [-v]`, `service list [-t]`, `service call`, `interface show` and
`topic echo`'s wait print what ros2cli (Jazzy, ros2cli 0.32.2) prints: the texts below are
ros2cli's formats, filled with the endpoints impedance_controller declares (vuf_msgs_py).
The same verbs were compared line for line with the real ros2cli on a running graph
(../shared/tools/ros2cli-check; docs/cli.md)."""
import os
import subprocess
import sys
import time
from pathlib import Path

import pytest

from vuf_bringup.process import NodeProcess, isolated_env
from vuf_msgs_py import topics

VUF = str(Path(sys.executable).with_name("vuf"))
SUPPORT = Path(__file__).resolve().parents[1] / "support"
PARAM_SERVICES = ("describe_parameters", "get_parameter_types", "get_parameters", "get_type_description",
                  "list_parameters", "set_parameters", "set_parameters_atomically")
SERVICE_TYPES = {"describe_parameters": "rcl_interfaces/srv/DescribeParameters",
                 "get_parameter_types": "rcl_interfaces/srv/GetParameterTypes",
                 "get_parameters": "rcl_interfaces/srv/GetParameters",
                 "get_type_description": "type_description_interfaces/srv/GetTypeDescription",
                 "list_parameters": "rcl_interfaces/srv/ListParameters",
                 "set_parameters": "rcl_interfaces/srv/SetParameters",
                 "set_parameters_atomically": "rcl_interfaces/srv/SetParametersAtomically",
                 "reset": "std_srvs/srv/Trigger", "zero_ft": "std_srvs/srv/Trigger"}


def run_together(*commands: tuple, timeout: float = 60.0) -> list:
    """Independent vuf commands at once (each spins for discovery): results in order."""
    procs = [subprocess.Popen([VUF, *args], env=dict(os.environ), stdout=subprocess.PIPE,
                              stderr=subprocess.PIPE, text=True) for args in commands]
    out = []
    try:
        for proc in procs:
            stdout, stderr = proc.communicate(timeout=timeout)
            out.append((proc.returncode, stdout, stderr))
    finally:
        for proc in procs:
            if proc.poll() is None:
                proc.kill()
                proc.wait()
    return out


@pytest.fixture
def controller(launch, ros_probe):
    """impedance_controller, up with every endpoint (its ~/reset is the last one it creates)."""
    from std_srvs.srv import Trigger

    _context, node, executor = ros_probe
    launch.start("impedance_controller")
    client = node.create_client(Trigger, "/impedance_controller/reset")
    deadline = time.monotonic() + 60.0
    while not client.service_is_ready():
        assert time.monotonic() < deadline, "impedance_controller's ~/reset never came up"
        executor.spin_once(timeout_sec=0.05)
    return launch


def expected_node_info() -> str:
    name = "/impedance_controller"
    services = sorted((f"{name}/{s}", SERVICE_TYPES[s])
                      for s in (*PARAM_SERVICES, "reset", "zero_ft"))
    publishers = sorted([(topics.OFFSET, topics.TOPICS[topics.OFFSET].type),
                         (topics.IMPEDANCE_STATE, topics.TOPICS[topics.IMPEDANCE_STATE].type),
                         (topics.DIAGNOSTICS, topics.TOPICS[topics.DIAGNOSTICS].type),
                         ("/parameter_events", "rcl_interfaces/msg/ParameterEvent"),
                         ("/rosout", "rcl_interfaces/msg/Log")])

    def section(title, entries):
        return [f"  {title}:", "\n".join(f"    {n}: {t}" for n, t in entries)]

    lines = [name, *section("Subscribers", [(topics.EE_POSE, topics.TOPICS[topics.EE_POSE].type),
                                            (topics.WRENCH, topics.TOPICS[topics.WRENCH].type)]),
             *section("Publishers", publishers), *section("Service Servers", services),
             *section("Service Clients", []), *section("Action Servers", []), *section("Action Clients", [])]
    return "\n".join(lines) + "\n"


def test_graph_verbs_print_ros2cli_text(controller):
    node_info, missing, info, info_v, services, services_t, call, zero = run_together(
        ("node", "info", "/impedance_controller"),
        ("node", "info", "/no_such_node", "--timeout", "1"),
        ("topic", "info", topics.OFFSET),
        ("topic", "info", "-v", topics.OFFSET),
        ("service", "list"),
        ("service", "list", "-t"),
        ("service", "call", "/impedance_controller/reset", "std_srvs/srv/Trigger"),
        ("service", "call", "/impedance_controller/zero_ft", "std_srvs/srv/Trigger"))
    assert node_info[0] == 0, node_info[2]
    assert node_info[1] == expected_node_info()
    assert missing[0] == 1 and missing[2] == "Unable to find node '/no_such_node'\n"

    assert info == (0, "Type: geometry_msgs/msg/Vector3Stamped\nPublisher count: 1\nSubscription count: 0\n", "")
    blocks = info_v[1].split("\n\n")
    assert blocks[:2] == ["Type: geometry_msgs/msg/Vector3Stamped", "Publisher count: 1"]
    endpoint = blocks[2].splitlines()
    assert endpoint[:3] == ["Node name: impedance_controller", "Node namespace: /",
                            "Topic type: geometry_msgs/msg/Vector3Stamped"]
    assert endpoint[3].startswith("Topic type hash: RIHS01_") and endpoint[4] == "Endpoint type: PUBLISHER"
    assert endpoint[6:9] == ["QoS profile:", "  Reliability: RELIABLE", "  History (Depth): UNKNOWN"]
    assert blocks[3:] == ["Subscription count: 0", ""]

    mine = [f"/impedance_controller/{s}" for s in sorted((*PARAM_SERVICES, "reset", "zero_ft"))]
    listed = services[1].splitlines()
    assert [s for s in listed if s.startswith("/impedance_controller/")] == mine
    assert not any(s.startswith("/_") for s in listed), "hidden services only with --include-hidden-services"
    assert "/impedance_controller/reset [std_srvs/srv/Trigger]" in services_t[1].splitlines()
    assert len(services_t[1].splitlines()) == len(listed)

    assert call[0] == 0, call[2]
    assert call[1].endswith("requester: making request: std_srvs.srv.Trigger_Request()\n\n"
                            "response:\nstd_srvs.srv.Trigger_Response(success=True, message='no fault latched')\n\n")
    # no wrench yet: the start-up zeroing waits for its first sample, a second one is refused
    assert zero[0] == 0, zero[2]
    assert zero[1].endswith("response:\nstd_srvs.srv.Trigger_Response(success=False, message='refused: a zeroing "
                            "is already running (0 of 50 samples)')\n\n")


def test_service_call_refusals_word_it_like_ros2(ros_domain):
    bad_type, not_service, bad_field, bad_value = run_together(
        ("service", "call", "/x", "std_srvs/srv/Nope"),
        ("service", "call", "/x", "std_msgs/msg/String"),
        ("service", "call", "/x", "std_srvs/srv/Trigger", "{a: 1}"),
        ("service", "call", "/x", "rcl_interfaces/srv/GetParameters", "{names: 5}"))
    assert bad_type == (1, "", "The passed service type is invalid\n")
    assert bad_field == (1, "", "Failed to populate field: 'Trigger_Request' object has no attribute 'a'\n")
    assert not_service == (1, "", "The passed type is not a service\n")
    assert bad_value == (1, "", "Failed to populate field: Value '5' is expected to be a dictionary but is a int\n")


def test_service_call_fills_the_request_from_yaml(launch, tmp_path):
    """A SetBool server (tests/support) answers with what it got: the request's YAML arrived."""
    launch.start("setbool_server", cmd=[sys.executable, str(SUPPORT / "setbool_server.py")])
    (code, out, err), = run_together(("service", "call", "/setbool_server/set", "std_srvs/srv/SetBool",
                                      "{data: true}"))
    assert code == 0, err
    assert "requester: making request: std_srvs.srv.SetBool_Request(data=True)\n" in out
    assert "std_srvs.srv.SetBool_Response(success=True, message='data=True')" in out


def interface_file(identifier: str) -> str:
    pkg, ns, name = identifier.split("/")
    return (Path(sys.prefix) / "share" / pkg / ns / f"{name}.{ns}").read_text()


def test_interface_show_expands_nested_types():
    (code, out, err), (code2, bare, _), (code3, missing, why) = run_together(
        ("interface", "show", "geometry_msgs/msg/Vector3Stamped"),
        ("interface", "show", "std_srvs/srv/Trigger"),
        ("interface", "show", "std_msgs/Header"))
    assert code == code2 == 0, err
    assert bare == interface_file("std_srvs/srv/Trigger").rstrip("\n") + "\n", "no nested type: the file"
    lines = out.splitlines()
    top = [line for line in lines if not line.startswith("\t")]
    assert top == [line.rstrip() for line in interface_file("geometry_msgs/msg/Vector3Stamped").splitlines()]
    header = lines.index("std_msgs/Header header")
    assert lines[header + 1:header + 5] == ["\tbuiltin_interfaces/Time stamp", "\t\tint32 sec",
                                            "\t\tuint32 nanosec", "\tstring frame_id"], \
        "nested definitions without their comments and blank lines, one tab per level"
    assert lines[-3:] == ["\tfloat64 x", "\tfloat64 y", "\tfloat64 z"]
    assert code3 == 1 and why == "Invalid name 'std_msgs/Header'. Expected three parts separated by '/'\n"


def test_echo_waits_for_a_late_publisher(launch, tmp_path):
    """Without --timeout, echo waits as ros2 does (it gave up after 5 s before issue 16)."""
    out = tmp_path / "echo.out"
    echo = NodeProcess("vuf", [VUF, "topic", "echo", topics.WRENCH, "--once"], isolated_env(launch.domain_id),
                       stdout_path=str(out))
    launch.processes.append(echo)
    deadline = time.monotonic() + 60.0
    while "does not appear to be published yet" not in out.read_text():
        assert echo.poll() is None and time.monotonic() < deadline, out.read_text()
        time.sleep(0.1)  # polling a file, not a synchronisation
    late = time.monotonic() + 7.0  # past the old 5 s give-up
    while time.monotonic() < late:
        assert echo.poll() is None, "echo gave up: " + out.read_text() + echo.stderr_tail()
        time.sleep(0.2)
    launch.start("wrench_talker", cmd=[sys.executable, str(SUPPORT / "wrench_talker.py")])
    assert echo.popen.wait(timeout=60) == 0, echo.stderr_tail()
    assert "frame_id: base_link" in out.read_text()
