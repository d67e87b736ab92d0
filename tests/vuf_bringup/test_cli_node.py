"""`vuf node list` sees a real node process and hides hidden nodes, as ros2 node list does."""
import os
import subprocess
import sys
from pathlib import Path

PARAM_NODE = Path(__file__).resolve().parents[1] / "support" / "param_node.py"
VUF = str(Path(sys.executable).with_name("vuf"))


def run_vuf(*args: str, timeout: float = 20.0) -> subprocess.CompletedProcess:
    return subprocess.run([VUF, *args], env=dict(os.environ), capture_output=True, text=True,
                          timeout=timeout)


def test_node_list_sees_talker_and_probe(launch):
    launch.start("param_node", cmd=[sys.executable, str(PARAM_NODE)])
    launch.start("param_node", "-r", "__node:=arm_talker", "-r", "__ns:=/arm", name="arm_talker",
                 cmd=[sys.executable, str(PARAM_NODE)])
    out = run_vuf("node", "list", "--spin-time", "8", timeout=30.0)  # room for discovery on a loaded CI machine
    assert out.returncode == 0, out.stderr
    names = out.stdout.splitlines()
    for name in ("/param_node", "/arm/arm_talker", "/vuf_test_probe"):
        assert name in names, out.stdout
    assert names == sorted(names)
    assert not any(n.startswith("/_") for n in names), "hidden nodes are listed without --all"
    # the CLI's own node is known locally at once: no discovery spin needed
    everything = run_vuf("node", "list", "--all", "--spin-time", "0.1").stdout.splitlines()
    assert any(n.startswith("/_vuf_cli_") for n in everything), everything


def test_a_hung_shutdown_is_cut_short_with_a_message(ros_domain):
    """CliNode.close() ends the process with its exit code and says so when ROS teardown hangs."""
    script = ("import time\n"
              "from vuf_bringup import cli_node\n"
              "cli_node.SHUTDOWN_GRACE_S = 0.5\n"
              "cli = cli_node.CliNode()\n"
              "cli.executor.shutdown = lambda timeout_sec=None: time.sleep(60)\n"
              "print('done', flush=True)\n"
              "cli.close(exit_code=0)\n")
    proc = subprocess.run([sys.executable, "-c", script], env=dict(os.environ), capture_output=True, text=True,
                          timeout=30)
    assert proc.returncode == 0 and proc.stdout == "done\n", proc
    assert "ROS shutdown did not finish within 0.5 s" in proc.stderr, proc.stderr
