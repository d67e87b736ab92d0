"""Start ROS nodes as processes, wait until the graph sees them, stop and reap them.

Used by the orchestrator and by the tests: every process started here is stopped with
SIGINT, then SIGTERM, then SIGKILL (each with a timeout) and reaped, so none outlives its owner.
"""
from __future__ import annotations

import os
import re
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Dict, List, Mapping, Optional, Sequence

PACKAGE_OF_EXECUTABLE: Dict[str, str] = {
    "arm_sim": "vuf_arm_sim",
    "impedance_controller": "vuf_controller",
    "ik_pid": "vuf_controller",
    "mcap_recorder": "vuf_bringup",
    "foxglove_bridge": "vuf_bringup",
    "vuf_container": "vuf_bringup",
}


def isolated_env(domain_id: int, base: Optional[Mapping[str, str]] = None) -> Dict[str, str]:
    """An environment for one isolated graph: its own domain, discovery on localhost only."""
    env = joined_env(domain_id, base)
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    return env


def joined_env(domain_id: int, base: Optional[Mapping[str, str]] = None) -> Dict[str, str]:
    """An environment for a graph in the user's domain: the user's discovery settings are kept
    (localhost when none is set, DESIGN §9), so the user's own tools see the graph."""
    from .domain import check_domain_id

    check_domain_id(domain_id, "ROS_DOMAIN_ID")
    env = dict(os.environ if base is None else base)
    env["ROS_DOMAIN_ID"] = str(domain_id)
    env.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    env.setdefault("PYTHONUNBUFFERED", "1")
    if "AMENT_PREFIX_PATH" not in env:
        env["AMENT_PREFIX_PATH"] = sys.prefix
    return env


def executable_command(executable: str) -> List[str]:
    """Command that runs one of our executables: the console script next to this Python, else
    `ros2 run` style lookup via the ament index (lib/<pkg>/<exe>)."""
    package = PACKAGE_OF_EXECUTABLE.get(executable)
    if package is None:
        raise ValueError(f"unknown executable {executable!r}: expected one of {sorted(PACKAGE_OF_EXECUTABLE)}")
    script = Path(sys.executable).with_name(executable)
    if script.exists():
        return [str(script)]
    for prefix in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep):
        candidate = Path(prefix) / "lib" / package / executable
        if prefix and candidate.exists():
            return [str(candidate)]
    found = shutil.which(executable)
    if found:
        return [found]
    raise FileNotFoundError(f"executable {executable!r} of package {package!r} not found next to "
                            f"{sys.executable} nor under AMENT_PREFIX_PATH lib/{package}/")


@dataclass
class StopResult:
    name: str
    returncode: int
    signal_used: str  # "exited", "SIGINT", "SIGTERM" or "SIGKILL"
    seconds: float


class NodeProcess:
    """One node (or any command) as a child process with its stderr captured to a file:
    `stderr_path` (kept: a run's logs/), else a temporary file whose text is read back and the
    file removed once the process is stopped."""

    def __init__(self, name: str, cmd: Sequence[str], env: Mapping[str, str],
                 cwd: Optional[str] = None, stdout_path: Optional[str] = None,
                 stderr_path: Optional[Path] = None) -> None:
        self.name = name
        self.cmd = list(cmd)
        self.stderr_path = Path(stderr_path) if stderr_path is not None else None
        self._stderr_text: Optional[str] = None  # a removed temporary file's text
        if self.stderr_path is not None:
            self.stderr_path.parent.mkdir(parents=True, exist_ok=True)
            self._stderr = open(self.stderr_path, "wb")
        else:
            slug = re.sub(r"[^A-Za-z0-9_.-]+", "_", name).strip("_")  # "vuf_container (a, b)": no spaces
            self._stderr = tempfile.NamedTemporaryFile(prefix=f"vuf-{slug}-", suffix=".stderr", delete=False)
        self._stdout = open(stdout_path, "wb") if stdout_path else subprocess.DEVNULL
        self.popen = subprocess.Popen(self.cmd, env=dict(env), cwd=cwd, stdin=subprocess.DEVNULL,
                                      stdout=self._stdout, stderr=self._stderr,
                                      start_new_session=True)

    @property
    def pid(self) -> int:
        return self.popen.pid

    def poll(self) -> Optional[int]:
        return self.popen.poll()

    def stderr_tail(self, lines: int = 20) -> str:
        """The last lines the process wrote to stderr (also after `stop`)."""
        if self._stderr_text is not None:
            text = self._stderr_text
        else:
            if not self._stderr.closed:
                self._stderr.flush()
            text = Path(self._stderr.name).read_text(errors="replace")
        return "\n".join(text.splitlines()[-lines:])

    def send(self, sig: int) -> None:
        if self.popen.poll() is None:
            try:
                os.killpg(self.popen.pid, sig)
            except ProcessLookupError:
                pass

    def stop(self, sigint_timeout: float = 3.0, sigterm_timeout: float = 2.0,
             interrupted: bool = False) -> StopResult:
        """SIGINT, then SIGTERM, then SIGKILL; always reaps the process.
        interrupted=True: SIGINT was already sent, go on from SIGTERM."""
        start = time.monotonic()
        used = "SIGINT" if interrupted else "exited"
        steps = ((signal.SIGINT, sigint_timeout, "SIGINT"),
                 (signal.SIGTERM, sigterm_timeout, "SIGTERM"), (signal.SIGKILL, 5.0, "SIGKILL"))
        for sig, timeout, label in steps[1:] if interrupted else steps:
            if self.popen.poll() is not None:
                break
            used = label
            self.send(sig)
            try:
                self.popen.wait(timeout=timeout)
            except subprocess.TimeoutExpired:
                continue
        code = self.popen.wait()
        self._close_files()
        return StopResult(self.name, code, used, time.monotonic() - start)

    def _close_files(self) -> None:
        self._stderr.close()
        if self.stderr_path is None and self._stderr_text is None:  # a temporary file: nothing left in /tmp
            path = Path(self._stderr.name)
            self._stderr_text = path.read_text(errors="replace")
            path.unlink()
        if self._stdout is not subprocess.DEVNULL:
            self._stdout.close()

    def __repr__(self) -> str:
        return f"NodeProcess({self.name!r}, pid={self.pid}, returncode={self.popen.returncode})"


def wait_until(predicate: Callable[[], bool], timeout: float, poll: Callable[[], None],
               what: str) -> None:
    """Call `poll` until `predicate` holds; TimeoutError naming `what` after `timeout` s."""
    deadline = time.monotonic() + timeout
    while not predicate():
        if time.monotonic() > deadline:
            raise TimeoutError(f"timed out after {timeout:.1f} s waiting for {what}")
        poll()


def wait_for_nodes(probe_node, executor, names: Sequence[str], timeout: float = 20.0,
                   processes: Sequence[NodeProcess] = (),
                   proven: Callable[[], bool] = lambda: False) -> None:
    """Spin `executor` until every name in `names` is in the graph seen by `probe_node`, or
    `proven()` holds (a message from the nodes proves they run before discovery may say so).

    Fails early, naming the process, if one of `processes` exits while we wait."""
    wanted = {n.lstrip("/") for n in names}

    def seen() -> bool:
        for proc in processes:
            if proc.poll() is not None:
                raise RuntimeError(f"node {proc.name!r} died (exit code {proc.poll()}) before this process saw "
                                   f"it in the graph; last stderr lines:\n{proc.stderr_tail()}")
        if proven():
            return True
        present = {name for name, _ns in probe_node.get_node_names_and_namespaces()}
        return wanted <= present

    wait_until(seen, timeout, lambda: executor.spin_once(timeout_sec=0.05),
               f"nodes {sorted(wanted)} to appear in the graph")


def stop_many(processes: Sequence[NodeProcess], sigint_timeout: float = 2.0,
              sigterm_timeout: float = 0.5) -> List[StopResult]:
    """Stop several processes at once (SIGINT to all, then SIGTERM, then SIGKILL to the rest),
    so the total time is one timeout, not one per process; all are reaped."""
    alive = [p for p in processes if p.popen.returncode is None]
    for proc in alive:
        proc.send(signal.SIGINT)
    deadline = time.monotonic() + sigint_timeout
    for proc in alive:
        try:
            proc.popen.wait(timeout=max(0.0, deadline - time.monotonic()))
        except subprocess.TimeoutExpired:
            pass
    return [proc.stop(sigterm_timeout=sigterm_timeout, interrupted=True) for proc in alive]
