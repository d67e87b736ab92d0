"""`vuf compare SCENARIO --strategies a,b,c`: the same scenario with several strategies,
overlaid in one figure, with a markdown table of the metrics."""
from __future__ import annotations

import argparse
from pathlib import Path
from typing import List

from .. import scenario as scenarios
from ..analysis.figures import Run, compare_figure
from ..runner import ProgressBar, RunOutcome, run_scenario
from .run import add_scenario_arguments, check_composed

STRATEGIES = ("constant", "vuf_mraic", "ftsmc")


def register(parser: argparse.ArgumentParser) -> None:
    add_scenario_arguments(parser)
    parser.add_argument("--strategies", default="constant,ftsmc,vuf_mraic",
                        help="comma-separated strategies (default constant,ftsmc,vuf_mraic)")
    parser.add_argument("--out", type=Path, help="output directory (default out/compare-<scenario>)")
    parser.set_defaults(func=main)


def metrics_table(outcomes: List[RunOutcome]) -> str:
    def cell(v, fmt="{:.4f}"):
        return "—" if v is None else fmt.format(v)

    rows = ["| strategy | backend | ss error (N) | rms error (N) | max abs error (N) | overshoot (N) | settling (s) | RTF |",
            "|---|---|---|---|---|---|---|---|"]
    for o in outcomes:
        m, f = o.metrics, o.metrics["force"]
        backend = m["backend"] + (" (composed)" if m.get("graph") == "composed" else "")
        rows.append(f"| {m['strategy']} | {backend} | {cell(f['steady_state_error_N'])} | {cell(f['rms_error_N'])} | "
                    f"{cell(f['max_abs_error_N'])} | {cell(f['overshoot_N'])} | {cell(f['settling_time_s'], '{:.2f}')} | "
                    f"{cell(m['real_time_factor'], '{:.1f}')} |")
    return "\n".join(rows) + "\n"


def main(args) -> int:
    strategies = [s.strip() for s in args.strategies.split(",") if s.strip()]
    bad = [s for s in strategies if s not in STRATEGIES]
    if bad or not strategies:
        raise ValueError(f"--strategies {args.strategies!r}: expected a comma-separated subset of {list(STRATEGIES)}")
    base = scenarios.load(args.scenario, args.overrides, duration=args.duration)
    check_composed(args, base)
    out = args.out or Path("out") / f"compare-{base.name}"
    out.mkdir(parents=True, exist_ok=True)
    outcomes = []
    for strategy in strategies:
        scenario = scenarios.load(args.scenario, args.overrides, strategy=strategy, duration=args.duration)
        bar = ProgressBar(f"{scenario.name}/{strategy}/{args.backend}", scenario.run.duration)
        outcomes.append(run_scenario(scenario, args.backend, out / strategy, overwrite=args.overwrite, progress=bar,
                                     composed=args.composed))
    runs = [Run(o.series, o.scenario.task.f_r, o.scenario.name, o.scenario.controller.strategy) for o in outcomes]
    figure = compare_figure(runs, out / "compare.png", by="strategy")
    table = metrics_table(outcomes)
    (out / "metrics.md").write_text(f"# {base.name}: {', '.join(strategies)} ({args.backend} backend)\n\n" + table)
    print(table)
    print(f"figure {figure}\ntable  {out / 'metrics.md'}")
    return 0
