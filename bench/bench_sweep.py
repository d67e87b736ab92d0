"""Sweep engine throughput: the same grid serially (this process), on a LocalCluster (one worker
per core, start-up included) and once more from its records (all reused). One JSON line.

    python bench/bench_sweep.py [--runs 8] [--duration 5] [--workers 0]
"""
import argparse
import io
import json
import os
import platform
import tempfile
import time
from pathlib import Path

from vuf_bringup.sweep import grid as grids
from vuf_bringup.sweep.engine import Engine, Progress, run_all
from vuf_bringup.sweep.store import RunStore


def timed_sweep(specs, out: Path, engine: Engine):
    start = time.monotonic()
    with engine:
        records = run_all(specs, RunStore(out), engine, False, Progress(stream=io.StringIO()))
    assert all(r["status"] == "ok" for r in records.values()), [r["error"] for r in records.values()]
    return time.monotonic() - start, records


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=8)
    parser.add_argument("--duration", type=float, default=5.0)
    parser.add_argument("--workers", type=int, default=0, help="LocalCluster workers (default: one per core)")
    args = parser.parse_args()
    values = ",".join(str(40 + 10 * i) for i in range(args.runs))
    specs = grids.expand(["plane"], grids.parse_grid([f"controller.d={values}"]), strategy="constant",
                         duration=args.duration)
    out = {"bench": "sweep", "runs": args.runs, "sim_s_per_run": args.duration, "cores": os.cpu_count(),
           "machine": platform.node(), "python": platform.python_version(), "load_avg_1min": os.getloadavg()[0]}
    with tempfile.TemporaryDirectory() as tmp:
        serial_s, serial = timed_sweep(specs, Path(tmp) / "serial", Engine(serial=True))
        cluster_engine = Engine(workers=args.workers)
        cluster_s, cluster = timed_sweep(specs, Path(tmp) / "cluster", cluster_engine)
        reuse_s, _ = timed_sweep(specs, Path(tmp) / "cluster", Engine(workers=args.workers))
    same = all(serial[k]["metrics"]["force"] == cluster[k]["metrics"]["force"] for k in serial)
    out.update(serial_wall_s=round(serial_s, 2), cluster_wall_s=round(cluster_s, 2),
               cluster_workers=cluster_engine.workers, speedup=round(serial_s / cluster_s, 2),
               serial_runs_per_min=round(60 * args.runs / serial_s, 1),
               cluster_runs_per_min=round(60 * args.runs / cluster_s, 1),
               reuse_wall_s=round(reuse_s, 3), same_metrics=same)
    print(json.dumps(out))


if __name__ == "__main__":
    main()
