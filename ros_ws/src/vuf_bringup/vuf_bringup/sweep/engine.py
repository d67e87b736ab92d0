"""Where a sweep's runs execute, and the loop that files each result as it arrives.

`Engine` runs them on a Dask LocalCluster (default: one single-threaded worker process per
core), on an existing cluster (`--scheduler tcp://HOST:PORT`, started with the standard `dask
scheduler` / `dask worker` commands), or in this process one after another (`--serial`: the
reference the cluster's results are checked against, and the place for a debugger).

A run that raises comes back as a failed record (`task.execute` catches it). A worker that dies
mid-run loses nothing: the scheduler gives the run to another worker, up to Dask's
`distributed.scheduler.allowed-failures` (3) deaths, after which the run is recorded as failed
with Dask's KilledWorker message; a run the cluster cancels (scheduler gone) is recorded as
failed the same way. Failed runs are run again by the next invocation.
"""
from __future__ import annotations

import logging
import os
import signal
import sys
import threading
import time
import uuid
from dataclasses import dataclass, field
from typing import Any, Dict, Iterator, List, Optional, Sequence, TextIO, Tuple

from .grid import RunSpec
from .store import RunStore, base_record, failed_record
from .task import execute

CONNECT_TIMEOUT_S = 8.0  # the issue asks for a clear message within 10 s


class Engine:
    def __init__(self, scheduler: Optional[str] = None, workers: int = 0, serial: bool = False,
                 connect_timeout_s: float = CONNECT_TIMEOUT_S) -> None:
        if serial and scheduler:
            raise ValueError("--serial runs in this process; it cannot be combined with --scheduler")
        if workers < 0:
            raise ValueError(f"--workers {workers}: expected 0 (one per core) or more")
        self.scheduler, self.serial, self.timeout = scheduler, serial, connect_timeout_s
        self.workers = workers or (os.cpu_count() or 1)
        self.client = None
        self.cluster = None

    def __enter__(self) -> "Engine":
        return self

    def start(self) -> None:
        """Start the LocalCluster or connect to the scheduler (once; only when there is work)."""
        if self.serial or self.client is not None:
            return
        from distributed import Client, LocalCluster

        if self.scheduler:
            try:
                self.client = Client(self.scheduler, timeout=f"{self.timeout}s", set_as_default=False)
            except (OSError, TimeoutError) as exc:
                raise TimeoutError(f"cannot reach the Dask scheduler at {self.scheduler} within {self.timeout:g} s "
                                   f"({type(exc).__name__}: {exc}); is `dask scheduler` running there, and is the "
                                   f"port open?") from None
            except (ValueError, TypeError) as exc:
                raise ValueError(f"--scheduler {self.scheduler!r}: {exc}; expected tcp://HOST:PORT") from None
            if not self.worker_addresses():
                print(f"sweep: the scheduler at {self.scheduler} has no workers yet; the runs wait for one "
                      f"(`dask worker {self.scheduler}`)", file=sys.stderr, flush=True)
        else:
            # Ctrl-C in a terminal reaches the whole process group: the workers would die with a
            # KeyboardInterrupt traceback each while this process cancels their runs and closes
            # the cluster in order. A signal ignored at exec stays ignored in the child (Python then
            # installs no handler of its own), so the workers start with SIGINT ignored.
            main = threading.current_thread() is threading.main_thread()
            previous = signal.signal(signal.SIGINT, signal.SIG_IGN) if main else None
            try:
                self.cluster = LocalCluster(n_workers=self.workers, threads_per_worker=1, processes=True,
                                            dashboard_address=None, scheduler_port=0, silence_logs=logging.ERROR)
            finally:
                if previous is not None:
                    signal.signal(signal.SIGINT, previous)
            self.client = Client(self.cluster, set_as_default=False)

    def __exit__(self, *exc) -> None:
        if self.client is not None:
            self.client.close()
        if self.cluster is not None:
            self.cluster.close()
        self.client = self.cluster = None

    def worker_addresses(self) -> List[str]:
        if self.client is None:
            return []
        return sorted(self.client.scheduler_info(n_workers=-1)["workers"])

    def describe(self) -> str:
        if self.serial:
            return "this process, one run at a time (--serial)"
        n = len(self.worker_addresses())
        where = f"scheduler {self.scheduler}" if self.scheduler else "a LocalCluster"
        return f"{where} with {n} worker{'s' if n != 1 else ''}"

    def results(self, specs: Sequence[RunSpec], keep_dirs: Dict[str, Optional[str]]
                ) -> Iterator[Tuple[RunSpec, Dict[str, Any]]]:
        """(spec, record) for each run, in the order they finish."""
        if not specs:
            return
        self.start()
        if self.serial:
            for spec in specs:
                record = base_record(spec)
                record.update(execute(spec.task(keep_dirs.get(spec.run_id))))
                yield spec, record
            return
        yield from self._cluster_results(specs, keep_dirs)

    def _cluster_results(self, specs, keep_dirs):
        from distributed import as_completed

        token = uuid.uuid4().hex[:8]  # keys unique to this invocation: another client may run the same id
        futures = {self.client.submit(execute, spec.task(keep_dirs.get(spec.run_id)), pure=False,
                                      key=f"vuf-run-{spec.run_id}-{token}"): spec for spec in specs}
        try:
            for future in as_completed(list(futures), loop=self.client.loop):
                spec = futures[future]
                if future.status == "finished":
                    record = base_record(spec)
                    record.update(future.result())
                else:
                    reason = future.exception() if future.status == "error" else "the cluster cancelled it"
                    name = type(reason).__name__ if isinstance(reason, BaseException) else "Cancelled"
                    record = failed_record(spec, f"{name}: {reason}")
                future.release()
                yield spec, record
        finally:  # Ctrl-C or an error here: nothing keeps running for nobody
            pending = [f for f in futures if not f.done()]
            if pending:
                self.client.cancel(pending)


@dataclass
class Progress:
    """One line per finished run (done/total, failures, ETA); the summary at the end."""

    stream: TextIO = field(default_factory=lambda: sys.stderr)
    total: int = 0
    reused: int = 0
    computed: int = 0
    failed: List[Dict[str, Any]] = field(default_factory=list)
    start: float = field(default_factory=time.monotonic)

    def begin(self, total: int, reused: int, where: str) -> None:
        self.total, self.reused, self.start = total, reused, time.monotonic()
        todo = total - reused
        self._say(f"sweep: {total} runs, {reused} reused from earlier, "
                  + (f"{todo} to run on {where}" if todo else "nothing to run"))

    def done(self, spec: RunSpec, record: Dict[str, Any]) -> None:
        self.computed += 1
        if record["status"] != "ok":
            self.failed.append(record)
        finished = self.reused + self.computed
        elapsed = time.monotonic() - self.start
        remaining = self.total - finished
        eta = _clock(elapsed / self.computed * remaining) if remaining else "0s"
        wall = f"{record['wall_s']:.1f} s" if record.get("wall_s") is not None else "-"
        line = (f"[{finished:>{len(str(self.total))}}/{self.total}] {record['status']:<6} {spec.scenario} "
                f"{spec.label()}  ({wall}, {record.get('worker') or '-'})  {len(self.failed)} failed  ETA {eta}")
        if record["status"] != "ok":
            line += f"\n    {(record.get('error') or '').splitlines()[0] if record.get('error') else ''}"
        self._say(line)

    def summary(self, out_dir, interrupted: bool = False) -> str:
        finished = self.reused + self.computed
        head = "sweep interrupted" if interrupted else "sweep done"
        lines = [f"{head}: {finished}/{self.total} runs recorded ({self.reused} reused, {self.computed} run now, "
                 f"{len(self.failed)} failed) in {_clock(time.monotonic() - self.start)}"]
        for record in self.failed[:10]:
            lines.append(f"  failed {record['run']} {record['scenario']} {record['grid']}: {record['error']}")
        if len(self.failed) > 10:
            lines.append(f"  ... and {len(self.failed) - 10} more (status column of sweep.csv)")
        if interrupted or self.failed:
            lines.append(f"  run the same command again to compute the {'rest' if interrupted else 'failed runs'}; "
                         f"finished runs are kept in {out_dir}/runs")
        return "\n".join(lines)

    def _say(self, text: str) -> None:
        self.stream.write(text + "\n")
        self.stream.flush()


def _clock(seconds: float) -> str:
    seconds = int(round(seconds))
    h, rest = divmod(seconds, 3600)
    m, s = divmod(rest, 60)
    return f"{h}h{m:02d}m{s:02d}s" if h else f"{m}m{s:02d}s" if m else f"{s}s"


def run_all(specs: Sequence[RunSpec], store: RunStore, engine: Engine, keep_runs: bool,
            progress: Progress) -> Dict[str, Dict[str, Any]]:
    """Records of every spec (reused or run now), each filed in `store` as it arrives."""
    records: Dict[str, Dict[str, Any]] = {}
    todo = []
    for spec in specs:
        record = store.reusable(spec, keep_runs)
        if record is not None:
            records[spec.run_id] = record
        else:
            todo.append(spec)
    if todo:
        from ..precompile import ensure_compiled

        ensure_compiled(progress._say)  # once here, not in every worker at once
        engine.start()
    progress.begin(len(specs), len(records), engine.describe() if todo else "")
    keep = {s.run_id: str(store.keep_dir(s.run_id)) for s in todo} if keep_runs else {}
    for spec, record in engine.results(todo, keep):
        store.put(record)
        records[spec.run_id] = record
        progress.done(spec, record)
    return records
