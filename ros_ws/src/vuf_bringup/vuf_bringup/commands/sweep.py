"""`vuf sweep SCENARIO --grid section.key=v1,v2,... [--grid ...]`: a scenario (or several) over
the Cartesian product of parameter values, on a Dask cluster, resumable, with tables and maps.

    vuf sweep plane --grid environment.k_e=log:100:30000:6 --grid task.f_r=1,5,10,20 \\
        --grid controller.strategy=constant,vuf_mraic,ftsmc --scenarios incline,sine \\
        --duration 25 --map environment.k_e,task.f_r

Runs go to a LocalCluster (one worker per core) unless `--scheduler tcp://HOST:PORT` names a
running one, or `--serial` keeps them in this process. Each finished run is filed under
OUT/runs as it arrives; running the same command again reuses them. The exit status is the
number of failed runs (at most 100), 0 when all succeeded; 130 after Ctrl-C.
"""
from __future__ import annotations

import argparse
from pathlib import Path

from ..runner import BACKENDS
from ..sweep import grid as grids
from ..sweep.engine import Engine, Progress, run_all
from ..sweep.store import RunStore
from ..sweep.tables import write_tables

MAX_EXIT = 100


def add_engine_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--scheduler", metavar="tcp://HOST:PORT",
                        help="run on this Dask scheduler (started with `dask scheduler`; workers with `dask worker`)")
    parser.add_argument("--workers", type=int, default=0,
                        help="LocalCluster worker processes (default: one per core)")
    parser.add_argument("--serial", action="store_true", help="run in this process, one run at a time (no Dask)")


def add_run_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("scenario", nargs="?", help="a shipped scenario or a YAML file")
    parser.add_argument("--scenarios", metavar="A,B,C", help="more scenarios: every grid point runs on each")
    parser.add_argument("--set", dest="overrides", action="append", default=[], metavar="SECTION.KEY=VALUE",
                        help="fixed override for every run (repeatable)")
    parser.add_argument("--strategy", choices=("constant", "vuf_mraic", "ftsmc"))
    parser.add_argument("--duration", type=float, help="sim duration of every run (s)")
    parser.add_argument("--backend", choices=BACKENDS, default="core")


def register(parser: argparse.ArgumentParser) -> None:
    add_run_arguments(parser)
    parser.add_argument("--grid", action="append", default=[], metavar="SECTION.KEY=V1,V2,...",
                        help="values to sweep, or log:LO:HI:N / lin:LO:HI:N (repeatable: the runs are the "
                             "Cartesian product); the key scenario sweeps scenarios")
    add_engine_arguments(parser)
    parser.add_argument("--keep-runs", action="store_true",
                        help="keep each run's bag, metrics.json and figures in OUT/runs/<run id>/ (on its worker)")
    parser.add_argument("--map", metavar="KEY1,KEY2", help="draw heatmaps over these two grid keys at the end")
    parser.add_argument("--metrics", metavar="EXPR,...", help="metrics for --map (default: see vuf map --help)")
    parser.add_argument("--out", type=Path, help="output directory (default out/sweep-<scenario>)")
    parser.set_defaults(func=main)


def main(args) -> int:
    grid = grids.parse_grid(args.grid)
    names = grids.scenario_list(args.scenario, args.scenarios)
    if not grid and len(names) < 2:
        raise ValueError("vuf sweep needs at least one --grid section.key=v1,v2,... (or several scenarios)")
    specs = grids.expand(names, grid, args.overrides, args.strategy, args.duration, args.backend)
    axes = None
    if args.map:
        from ..sweep.maps import parse_axes

        axes = parse_axes(args.map, [k for k, _ in grid] + ([grids.SCENARIO_KEY] if len(names) > 1 else []))
    stem = Path(names[0]).stem if names else "grid"
    out = args.out or Path("out") / f"sweep-{stem}"
    store = RunStore(out)
    progress = Progress()
    records = {}
    interrupted = False
    try:
        with Engine(args.scheduler, args.workers, args.serial) as engine:
            records = run_all(specs, store, engine, args.keep_runs, progress)
    except KeyboardInterrupt:
        interrupted = True
    ordered = [records.get(s.run_id) or store.get(s.run_id) for s in specs]
    ordered = [r for r in ordered if r is not None]
    title = f"vuf sweep: {len(ordered)}/{len(specs)} runs recorded"
    paths = write_tables(out, ordered, title)
    print(progress.summary(out, interrupted))
    print("tables " + ", ".join(str(p) for p in paths))
    if axes and not interrupted:
        from ..sweep.maps import draw_maps

        for path in draw_maps(out, axes, args.metrics):
            print(f"map    {path}")
    if interrupted:
        return 130
    return min(len(progress.failed), MAX_EXIT)
