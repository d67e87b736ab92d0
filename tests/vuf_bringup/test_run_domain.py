"""`vuf run` joins the user's ROS domain (issue 16): a second terminal with the same
ROS_DOMAIN_ID lists the running nodes and tunes a gain while the loop runs; --isolated takes a
free domain and says which; a domain that already runs a graph is refused."""
import os
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml

from vuf_bringup import domain as domains

VUF = str(Path(sys.executable).with_name("vuf"))


def vuf(*args: str, timeout: float = 60.0) -> subprocess.CompletedProcess:
    """A command in the "second terminal": the test's environment, its ROS_DOMAIN_ID included."""
    return subprocess.run([VUF, *args], env=dict(os.environ), capture_output=True, text=True, timeout=timeout)


def start_run(tmp_path: Path, name: str, *args: str) -> tuple:
    err = tmp_path / f"{name}.stderr"
    out = tmp_path / f"{name}.stdout"
    proc = subprocess.Popen([VUF, "run", "plane", "--out", str(tmp_path / name), *args], env=dict(os.environ),
                            stdout=open(out, "w"), stderr=open(err, "w"), start_new_session=True)
    return proc, out, err


def wait_for_text(path: Path, text: str, proc, timeout: float = 60.0) -> str:
    deadline = time.monotonic() + timeout
    while text not in path.read_text():
        assert proc.poll() is None or text in path.read_text(), f"exited {proc.poll()}: {path.read_text()}"
        assert time.monotonic() < deadline, f"{text!r} not in {path.read_text()!r}"
        time.sleep(0.1)  # polling a file the process writes, not a synchronisation
    return path.read_text()


def _state(echo: subprocess.CompletedProcess) -> dict:
    """The first echoed /impedance/state by its labels (dim[i].label names data[i])."""
    msg = yaml.safe_load(echo.stdout.split("---\n")[0])
    assert msg, echo.stderr
    return {d["label"]: v for d, v in zip(msg["layout"]["dim"], msg["data"])}


def test_second_terminal_lists_and_tunes_the_running_graph(ros_domain, stop_vuf_run, tmp_path):
    assert os.environ["ROS_DOMAIN_ID"] == str(ros_domain)
    proc, _out, err = start_run(tmp_path, "run", "--duration", "120")
    try:
        first = wait_for_text(err, "\n", proc).splitlines()[0]
        assert first == f"plane/constant/ros: node graph in ROS_DOMAIN_ID {ros_domain} " \
                        "(the environment's ROS_DOMAIN_ID)"
        deadline = time.monotonic() + 90.0
        while True:  # the nodes start a few seconds after the first line
            nodes = vuf("node", "list", "--spin-time", "5").stdout.splitlines()
            if {"/arm_sim", "/impedance_controller", "/ik_pid", "/mcap_recorder"} <= set(nodes):
                break
            assert proc.poll() is None and time.monotonic() < deadline, (nodes, err.read_text())
        wait_for_text(err, " 0 % (", proc)
        # the loop is stepping, past the F/T zeroing window (50 samples, 0.1 s of sim time): the
        # states of that window carry the d of the controller's start, whatever the parameter
        # says since (seen once in a fresh-clone CI at 906f00f+: t = 0, d = 40 after d := 60)
        while _state(vuf("topic", "echo", "/impedance/state", "--once", "--timeout", "60"))["t"] <= 0.2:
            assert proc.poll() is None and time.monotonic() < deadline, err.read_text()
        changed = vuf("param", "set", "/impedance_controller", "d", "60.0")
        assert (changed.returncode, changed.stdout) == (0, "Set parameter successful\n"), changed.stderr
        got = vuf("param", "get", "/impedance_controller", "d")
        assert got.stdout == "Double value is: 60.0\n", got
        # the running loop uses it: the next labelled states carry d = 60 (dim[i].label names data[i])
        state = _state(vuf("topic", "echo", "/impedance/state", "--once", "--timeout", "60"))
        assert state["d"] == 60.0, state
        # a second graph in the same domain is refused, naming the domain
        # a hang guard, not a timing bound: the refusal takes ~8-12 s on a quiet machine (start-up,
        # discovery of the first graph, teardown) and over 60 s beside two busy loops and a graph
        busy = vuf("run", "plane", "--duration", "1", "--out", str(tmp_path / "second"), timeout=240)
        assert busy.returncode == 1 and f"ROS_DOMAIN_ID {ros_domain} already runs" in busy.stderr, busy.stderr
        assert proc.poll() is None, "the first run goes on"
    finally:
        stop_vuf_run(proc)


def test_isolated_run_prints_the_domain_it_took(ros_domain, tmp_path):
    result = vuf("run", "plane", "--isolated", "--duration", "0.2", "--out", str(tmp_path / "iso"), timeout=180)
    assert result.returncode == 0, result.stderr
    first = result.stderr.splitlines()[0]
    prefix = "plane/constant/ros: node graph in ROS_DOMAIN_ID "
    assert first.startswith(prefix) and first.endswith(" (--isolated: a free domain)"), first
    taken = int(first[len(prefix):].split()[0])
    assert taken != ros_domain, "the test's own (locked) domain is not free"
    assert f"  domain   ROS_DOMAIN_ID {taken} (--isolated: a free domain)" in result.stdout.splitlines()


def test_domain_choice_and_refusals(monkeypatch):
    monkeypatch.setenv("ROS_DOMAIN_ID", "17")
    assert domains.choose().id == 17 and domains.choose().source == "environment"
    assert domains.choose(domain=170).id == 170
    monkeypatch.delenv("ROS_DOMAIN_ID")
    assert domains.choose().id == 0, "unset: ROS's default"
    monkeypatch.setenv("ROS_DOMAIN_ID", "seven")
    with pytest.raises(ValueError, match="ROS_DOMAIN_ID='seven' in the environment is not an integer"):
        domains.choose()
    with pytest.raises(ValueError, match=r"--domain 300 out of range: expected an integer in 0\.\.232"):
        domains.choose(domain=300)
    with pytest.raises(ValueError, match="exclude each other"):
        domains.choose(domain=3, isolated=True)
    free = domains.choose(isolated=True)
    try:
        assert 1 <= free.id <= 100 and free.isolated
    finally:
        free.release()
    result = vuf("run", "plane", "--domain", "3", "--isolated")
    assert result.returncode == 2 and "not allowed with argument" in result.stderr


def test_one_graph_per_domain_on_this_machine_is_a_lock(ros_domain):
    """The lock answers at once whatever the load (discovery alone let a second graph join the
    first beside busy loops); another process sees the holder's pid; closing releases it."""
    held, holder = domains.lock_graph(ros_domain)
    try:
        assert held is not None and holder == ""
        probe = ("import sys; from vuf_bringup import domain as d; h, who = d.lock_graph(int(sys.argv[1])); "
                 "print('free' if h is not None else 'held by ' + who)")
        other = subprocess.run([sys.executable, "-c", probe, str(ros_domain)], capture_output=True, text=True,
                               timeout=120)
        assert other.stdout.strip() == f"held by {os.getpid()}", other
    finally:
        held.close()
    again, _ = domains.lock_graph(ros_domain)
    assert again is not None
    again.close()
    with pytest.raises(ValueError):
        domains.lock_graph(500)
