"""`vuf sweep SCENARIO --grid section.key=v1,v2,... [--grid ...]`: a scenario over the
Cartesian product of parameter values, runs spread over the cores, one metrics table."""
from __future__ import annotations

import argparse
import itertools
import json
import os
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path
from typing import Dict, List, Sequence, Tuple

from .. import scenario as scenarios
from ..runner import BACKENDS, run_scenario


def parse_grid(entries: Sequence[str]) -> List[Tuple[str, List[str]]]:
    grid = []
    for entry in entries:
        key, sep, values = entry.partition("=")
        items = [v.strip() for v in values.split(",") if v.strip()]
        if not sep or not key or not items:
            raise ValueError(f"--grid {entry!r}: expected section.key=v1,v2,...")
        grid.append((key.strip(), items))
    if not grid:
        raise ValueError("vuf sweep needs at least one --grid section.key=v1,v2,...")
    return grid


def _run(name: str, overrides: Tuple[str, ...], strategy, duration, backend: str, out: str) -> Dict:
    sc = scenarios.load(name, overrides, strategy=strategy, duration=duration)
    outcome = run_scenario(sc, backend, Path(out), overwrite=True, figures=False)
    return {"overrides": list(overrides), "metrics": outcome.metrics}


def register(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("scenario")
    parser.add_argument("--grid", action="append", default=[], metavar="SECTION.KEY=V1,V2,...",
                        help="values to sweep (repeatable: the runs are the Cartesian product)")
    parser.add_argument("--set", dest="overrides", action="append", default=[], metavar="SECTION.KEY=VALUE")
    parser.add_argument("--strategy", choices=("constant", "vuf_mraic", "ftsmc"))
    parser.add_argument("--duration", type=float)
    parser.add_argument("--backend", choices=BACKENDS, default="core")
    parser.add_argument("--workers", type=int, default=0, help="parallel runs (default: one per core)")
    parser.add_argument("--out", type=Path, help="output directory (default out/sweep-<scenario>)")
    parser.set_defaults(func=main)


def main(args) -> int:
    grid = parse_grid(args.grid)
    scenarios.load(args.scenario, args.overrides, strategy=args.strategy, duration=args.duration)  # validate early
    combos = [tuple(args.overrides) + tuple(f"{k}={v}" for k, v in zip([g[0] for g in grid], values))
              for values in itertools.product(*[g[1] for g in grid])]
    for combo in combos:  # refuse a bad value before anything runs
        scenarios.load(args.scenario, combo, strategy=args.strategy, duration=args.duration)
    out = args.out or Path("out") / f"sweep-{Path(args.scenario).stem}"
    out.mkdir(parents=True, exist_ok=True)
    workers = args.workers or min(len(combos), os.cpu_count() or 1)
    results = []
    with ProcessPoolExecutor(max_workers=workers) as pool:
        futures = [pool.submit(_run, args.scenario, combo, args.strategy, args.duration, args.backend,
                               str(out / f"run{i:03d}")) for i, combo in enumerate(combos)]
        for done, future in enumerate(as_completed(futures), 1):
            results.append(future.result())
            print(f"[{done}/{len(combos)}] {' '.join(results[-1]['overrides'][len(args.overrides):])}", flush=True)
    keys = [g[0] for g in grid]
    rows = ["| " + " | ".join(keys) + " | ss error (N) | rms error (N) | overshoot (N) | settling (s) |",
            "|" + "---|" * (len(keys) + 4)]
    order = {c: i for i, c in enumerate(combos)}
    for r in sorted(results, key=lambda r: order[tuple(r["overrides"])]):
        values = [o.split("=", 1)[1] for o in r["overrides"][len(args.overrides):]]
        f = r["metrics"]["force"]
        cells = [("—" if f[k] is None else f"{f[k]:.4f}") for k in
                 ("steady_state_error_N", "rms_error_N", "overshoot_N", "settling_time_s")]
        rows.append("| " + " | ".join(values + cells) + " |")
    table = "\n".join(rows) + "\n"
    (out / "sweep.md").write_text(table)
    (out / "sweep.json").write_text(json.dumps(results, indent=2) + "\n")
    print(table)
    print(f"table {out / 'sweep.md'}")
    return 0
