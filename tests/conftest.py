"""Shared fixtures: an isolated ROS domain per test, a probe node, and node processes that are
always stopped and reaped."""
from __future__ import annotations

import os
from pathlib import Path
from typing import Iterator, List

# One OpenBLAS thread (make test exports it too, before numpy loads): on the tests' small
# matrices a second thread only spins against the other core's work; processes the tests
# start inherit it.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import pytest  # noqa: E402

from vuf_bringup.orchestrator import lock_domain  # noqa: E402
from vuf_bringup.process import NodeProcess, executable_command, isolated_env, wait_for_nodes  # noqa: E402

REPO = Path(__file__).resolve().parents[1]


def pytest_configure(config):
    """Tests stop the processes they start with SIGINT. A run started as a background job of
    a non-interactive shell (`make test &`) inherits SIGINT and SIGQUIT ignored, and every
    child would inherit that too; a handled signal is reset to the default at exec instead."""
    import signal

    for sig in (signal.SIGINT, signal.SIGQUIT):
        if signal.getsignal(sig) == signal.SIG_IGN:
            signal.signal(sig, signal.default_int_handler if sig == signal.SIGINT else signal.SIG_DFL)
_started: List[NodeProcess] = []


@pytest.fixture
def ros_domain(monkeypatch) -> Iterator[int]:
    """A ROS_DOMAIN_ID of this test's own, discovery limited to localhost."""
    domain_id, handle = lock_domain()
    for key, value in isolated_env(domain_id, base={}).items():
        monkeypatch.setenv(key, value)
    monkeypatch.setenv("AMENT_PREFIX_PATH", os.environ.get("AMENT_PREFIX_PATH") or str(Path(os.sys.prefix)))
    try:
        yield domain_id
    finally:
        handle.close()


@pytest.fixture
def ros_probe(ros_domain):
    """(context, node, executor) in this test's domain; shut down afterwards."""
    import rclpy
    from rclpy.experimental import EventsExecutor

    context = rclpy.Context()
    rclpy.init(context=context, domain_id=ros_domain)
    node = rclpy.create_node("vuf_test_probe", context=context)
    executor = EventsExecutor(context=context)
    executor.add_node(node)
    try:
        yield context, node, executor
    finally:
        executor.shutdown()
        node.destroy_node()
        context.try_shutdown()


class Launcher:
    """Starts our executables in the test's domain; the fixture stops and reaps them."""

    def __init__(self, domain_id: int, probe) -> None:
        self.domain_id = domain_id
        self.probe = probe
        self.processes: List[NodeProcess] = []

    def start(self, executable: str, *ros_args: str, name: str | None = None, wait: bool = True,
              timeout: float = 30.0, cmd=None) -> NodeProcess:
        command = list(cmd) if cmd else executable_command(executable)
        if ros_args:
            command += ["--ros-args", *ros_args]
        proc = NodeProcess(name or executable, command, isolated_env(self.domain_id))
        self.processes.append(proc)
        _started.append(proc)
        if wait:
            _context, node, executor = self.probe
            wait_for_nodes(node, executor, [name or executable], timeout=timeout, processes=[proc])
        return proc

    def stop_all(self) -> None:
        for proc in reversed(self.processes):
            proc.stop()


@pytest.fixture
def launch(ros_domain, ros_probe) -> Iterator[Launcher]:
    launcher = Launcher(ros_domain, ros_probe)
    try:
        yield launcher
    finally:
        launcher.stop_all()


def pytest_sessionfinish(session, exitstatus):
    alive = [p for p in _started if p.poll() is None]
    for proc in alive:
        proc.stop()
    if alive:
        raise RuntimeError(f"processes outlived their tests and were killed: {alive}")


NODE_EXECUTABLES = ("arm_sim", "impedance_controller", "ik_pid", "mcap_recorder", "foxglove_bridge", "vuf_container")


def _node_children(pid: int) -> dict:
    """{executable: pid} of the graph nodes that are direct children of `pid`, from /proc (the
    full command line: `ps` cuts its args column to $COLUMNS, which CI may set to 80)."""
    found = {}
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            stat = (entry / "stat").read_text()
            argv = (entry / "cmdline").read_bytes().split(b"\0")
        except OSError:  # the process ended while we looked
            continue
        ppid = int(stat.rpartition(")")[2].split()[1])
        if ppid != pid:
            continue
        names = {Path(a.decode(errors="replace")).name for a in argv[:2]}
        for node in NODE_EXECUTABLES:
            if node in names:
                found[node] = int(entry.name)
    return found


@pytest.fixture
def node_children():
    """The function {executable: pid} of a process's node children (see _node_children)."""
    return _node_children


def _stop_vuf_run(proc) -> None:
    """Stop a `vuf run` subprocess a test started, and its node processes even if it cannot
    (SIGKILL of `vuf run` alone would leave its nodes running: each has its own session)."""
    import signal
    import subprocess

    if proc.poll() is not None:
        return
    nodes = _node_children(proc.pid)
    proc.send_signal(signal.SIGINT)  # the orchestrator stops its nodes
    try:
        proc.wait(timeout=15)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait()
    for pid in nodes.values():
        try:
            os.kill(pid, signal.SIGKILL)
        except ProcessLookupError:
            pass


@pytest.fixture
def stop_vuf_run():
    """The function that stops a `vuf run` subprocess and every node it started (see _stop_vuf_run)."""
    return _stop_vuf_run
