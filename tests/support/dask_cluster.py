"""Test helper: a real Dask cluster on localhost, started with the standard `dask scheduler` and
`dask worker` commands (as README tells users), each in its own session so that one SIGKILL to
its process group ends a worker and its nanny; everything is stopped and reaped by pid."""
from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Dict, List

DASK = str(Path(sys.executable).with_name("dask"))
START_TIMEOUT_S = 180.0  # imports on a loaded 2-core machine take long


def wait_until(condition, what: str, timeout: float = 300.0, proc=None) -> None:
    """Poll `condition` until it holds; fail if `proc` exits first or `timeout` passes."""
    deadline = time.monotonic() + timeout
    while not condition():
        if proc is not None and proc.poll() is not None:
            raise AssertionError(f"the process exited ({proc.returncode}) while waiting for {what}")
        assert time.monotonic() < deadline, f"no {what} within {timeout:g} s"
        time.sleep(0.05)


def ppid(pid: int) -> int:
    """Parent pid from /proc/<pid>/stat (field 4, after the command name in parentheses)."""
    return int(Path(f"/proc/{pid}/stat").read_text().rpartition(")")[2].split()[1])


class DaskCluster:
    def __init__(self, folder: Path, workers: int = 2) -> None:
        self.folder = Path(folder)
        self.folder.mkdir(parents=True, exist_ok=True)
        self.file = self.folder / "scheduler.json"
        self.n = workers
        self.scheduler = None
        self.workers: List[subprocess.Popen] = []
        self.address = ""

    def _start(self, name: str, args: List[str]) -> subprocess.Popen:
        log = open(self.folder / f"{name}.log", "w")
        try:
            return subprocess.Popen([DASK, *args], stdout=log, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
                                    start_new_session=True)
        finally:
            log.close()

    def __enter__(self) -> "DaskCluster":
        try:
            self.scheduler = self._start("scheduler", ["scheduler", "--host", "127.0.0.1", "--port", "0",
                                                       "--no-dashboard", "--scheduler-file", str(self.file)])
            self._wait(lambda: self.file.is_file() and self.file.stat().st_size > 0, "the scheduler file")
            self.address = json.loads(self.file.read_text())["address"]
            for i in range(self.n):
                self.workers.append(self._start(f"worker{i}", [
                    "worker", "--scheduler-file", str(self.file), "--host", "127.0.0.1", "--nworkers", "1",
                    "--nthreads", "1", "--no-dashboard", "--name", f"w{i}"]))
            self._wait(lambda: len(self.info()) >= self.n, f"{self.n} workers")
        except BaseException:
            self.stop()
            raise
        return self

    def __exit__(self, *exc) -> None:
        self.stop()

    def _wait(self, ready, what: str) -> None:
        deadline = time.monotonic() + START_TIMEOUT_S
        while not ready():
            for proc in [self.scheduler, *self.workers]:
                if proc is not None and proc.poll() is not None:
                    raise RuntimeError(f"a dask process exited with {proc.returncode} while waiting for {what}; "
                                       f"logs in {self.folder}")
            if time.monotonic() > deadline:
                raise TimeoutError(f"no {what} after {START_TIMEOUT_S:g} s; logs in {self.folder}")
            time.sleep(0.2)

    def info(self) -> Dict[str, dict]:
        """{worker address: the scheduler's info, plus the worker process's 'pid'} of the connected workers."""
        from distributed import Client

        if not self.address:
            return {}
        with Client(self.address, timeout="30s", set_as_default=False) as client:
            workers = client.scheduler_info(n_workers=-1)["workers"]
            pids = client.run(os.getpid) if workers else {}
            return {w: dict(info, pid=pids[w]) for w, info in workers.items() if w in pids}

    def processing(self) -> Dict[str, list]:
        from distributed import Client

        with Client(self.address, timeout="30s", set_as_default=False) as client:
            return {w: list(keys) for w, keys in client.processing().items()}

    def started_pid(self, worker_pid: int) -> int:
        """The pid we started (the nanny) whose child is this Dask worker process."""
        parent = ppid(worker_pid)
        assert parent in [p.pid for p in self.workers], f"worker pid {worker_pid} is not a child of our workers"
        return parent

    def kill_worker(self, started_pid: int) -> None:
        """SIGKILL a worker and its nanny (its own process group), and reap it."""
        proc = next(p for p in self.workers if p.pid == started_pid)
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait(timeout=60)

    def stop(self) -> None:
        procs = [p for p in [*self.workers, self.scheduler] if p is not None]
        for proc in procs:
            if proc.poll() is None:
                try:
                    os.killpg(proc.pid, signal.SIGTERM)
                except ProcessLookupError:
                    pass
        for proc in procs:
            try:
                proc.wait(timeout=30)
            except subprocess.TimeoutExpired:
                try:
                    os.killpg(proc.pid, signal.SIGKILL)
                except ProcessLookupError:
                    pass
                proc.wait(timeout=30)
