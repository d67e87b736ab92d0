"""The sweep's memory: one JSON record per finished run, `OUT/runs/<run id>.json`.

A record is written by the sweep process (not the worker: a worker on another machine does
not see OUT) the moment its run finishes, atomically (temporary file, then rename), so an
interrupted sweep loses at most the runs that were still computing. A later invocation with
the same output directory reuses every record of status "ok" whose run id it would compute;
failed runs are run again. Record fields:

    run, status ("ok" | "failed"), scenario, grid {key: value}, overrides, backend,
    resolved (the scenario as run), versions, metrics (metrics.json; null if failed),
    error and traceback (null if ok), worker (Dask address or "serial"), host, pid,
    wall_s (on the worker), finished (UTC ISO time), kept (the run's directory with
    --keep-runs, else null)
"""
from __future__ import annotations

import json
import os
import tempfile
import time
from pathlib import Path
from typing import Any, Dict, Optional

from .grid import RunSpec


class RunStore:
    def __init__(self, out_dir: Path) -> None:
        self.out_dir = Path(out_dir).resolve()
        self.dir = self.out_dir / "runs"
        self.dir.mkdir(parents=True, exist_ok=True)

    def record_path(self, run_id: str) -> Path:
        return self.dir / f"{run_id}.json"

    def keep_dir(self, run_id: str) -> Path:
        """Where a run keeps its bag, metrics.json and figures with --keep-runs (on the worker)."""
        return self.dir / run_id

    def get(self, run_id: str) -> Optional[Dict[str, Any]]:
        path = self.record_path(run_id)
        if not path.is_file():
            return None
        try:
            return json.loads(path.read_text())
        except json.JSONDecodeError:  # cannot happen through put(); a hand-edited file is run again
            return None

    def reusable(self, spec: RunSpec, keep_runs: bool) -> Optional[Dict[str, Any]]:
        """The finished record of this run, if it can stand for running it again."""
        record = self.get(spec.run_id)
        if record is None or record.get("status") != "ok":
            return None
        if keep_runs and not (record.get("kept") and (Path(record["kept"]) / "metrics.json").is_file()):
            return None  # asked for its bag now, and it was not kept (or not on this machine)
        return record

    def put(self, record: Dict[str, Any]) -> Path:
        path = self.record_path(record["run"])
        fd, tmp = tempfile.mkstemp(dir=self.dir, prefix=f".{record['run']}.", suffix=".tmp")
        with os.fdopen(fd, "w") as handle:
            json.dump(record, handle, indent=1, allow_nan=False)
            handle.write("\n")
        os.replace(tmp, path)
        return path


def base_record(spec: RunSpec) -> Dict[str, Any]:
    return {"run": spec.run_id, "status": None, "scenario": spec.scenario, "grid": spec.grid_values,
            "overrides": list(spec.overrides), "backend": spec.backend, "resolved": spec.resolved,
            "versions": spec.versions, "metrics": None, "error": None, "traceback": None, "worker": None,
            "host": None, "pid": None, "wall_s": None, "finished": None, "kept": None}


def failed_record(spec: RunSpec, error: str, worker: Optional[str] = None) -> Dict[str, Any]:
    """A run the cluster could not finish (its worker died, the scheduler went away)."""
    record = base_record(spec)
    record.update(status="failed", error=error, worker=worker, finished=utc_now())
    return record


def utc_now() -> str:
    return time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())
