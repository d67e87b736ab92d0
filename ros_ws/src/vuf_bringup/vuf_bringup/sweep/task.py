"""What a worker does with one run: rebuild the scenario, run it, return its metrics or its error.

This is the only sweep code that runs on the cluster. It takes and returns plain data (see
`RunSpec.task`), so a worker on another machine needs nothing but the same vuf-force install;
a worker whose packages differ from the sweep's refuses the run (its metrics would be filed
under a hash that does not describe them). An exception in the run is caught and returned as
the run's error: a run that raises fails alone, the sweep goes on.
"""
from __future__ import annotations

import math
import os
import shutil
import socket
import tempfile
import time
import traceback
from pathlib import Path
from typing import Any, Dict

from .. import scenario as scenarios
from .grid import package_versions
from .store import utc_now


def worker_name() -> str:
    """The Dask worker's address, or "serial" when the run is not on a Dask worker."""
    try:
        from distributed import get_worker

        return get_worker().address
    except (ImportError, ValueError):
        return "serial"


def finite(value: Any) -> Any:
    """NaN and infinities as None (JSON null), recursively: records are strict JSON."""
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, dict):
        return {k: finite(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [finite(v) for v in value]
    return value


def execute(task: Dict[str, Any]) -> Dict[str, Any]:
    """Run `task` (RunSpec.task()) here; returns the worker's part of the run's record."""
    from ..runner import run_scenario  # here, so that importing this module on a worker is cheap

    start = time.monotonic()
    result: Dict[str, Any] = {"status": "failed", "metrics": None, "error": None, "traceback": None,
                              "worker": worker_name(), "host": socket.gethostname(), "pid": os.getpid(),
                              "kept": None}
    keep = task.get("keep_dir")
    out = Path(keep) if keep else Path(tempfile.mkdtemp(prefix=f"vuf-sweep-{task['run']}-"))
    try:
        mine = package_versions()
        if mine != task["versions"]:
            raise RuntimeError(f"this worker has vuf-force packages {mine}, the sweep was submitted with "
                               f"{task['versions']}: install the same version on every machine")
        sc = scenarios.from_dict(task["scenario"], source=f"sweep run {task['run']}")
        if sc.to_dict() != task["scenario"]:
            raise RuntimeError("the scenario resolves differently on this worker than where the sweep started")
        outcome = run_scenario(sc, task["backend"], out, overwrite=True, figures=bool(keep))
        result.update(status="ok", metrics=finite(outcome.metrics), kept=str(out) if keep else None)
    except Exception as exc:  # the run's failure, recorded with it; the sweep goes on
        result.update(error=f"{type(exc).__name__}: {exc}", traceback=traceback.format_exc())
    finally:
        if not keep:
            shutil.rmtree(out, ignore_errors=True)
    result.update(wall_s=round(time.monotonic() - start, 3), finished=utc_now())
    return result
