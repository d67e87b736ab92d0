"""`vuf run SCENARIO`: one scenario through the node graph (or the core backend)."""
from __future__ import annotations

import argparse
from pathlib import Path

from .. import scenario as scenarios
from ..runner import BACKENDS, ProgressBar, run_scenario, summary


def add_scenario_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("scenario", help=f"a shipped scenario ({', '.join(scenarios.shipped())}) or a YAML file")
    parser.add_argument("--backend", choices=BACKENDS, default="ros",
                        help="ros: the node graph as processes (default); core: the same objects in one process")
    parser.add_argument("--duration", type=float, help="override the scenario's sim duration (s)")
    parser.add_argument("--set", dest="overrides", action="append", default=[], metavar="SECTION.KEY=VALUE",
                        help="override a scenario value (repeatable), e.g. --set controller.d=350")
    parser.add_argument("--overwrite", action="store_true", help="replace a non-empty output directory")


def register(parser: argparse.ArgumentParser) -> None:
    add_scenario_arguments(parser)
    parser.add_argument("--strategy", choices=("constant", "vuf_mraic", "ftsmc"),
                        help="impedance strategy (default: the scenario's)")
    parser.add_argument("--out", type=Path, help="output directory (default out/<scenario>-<strategy>-<backend>)")
    parser.set_defaults(func=main)


def main(args) -> int:
    scenario = scenarios.load(args.scenario, args.overrides, strategy=args.strategy, duration=args.duration)
    out = args.out or Path("out") / f"{scenario.name}-{scenario.controller.strategy}-{args.backend}"
    bar = ProgressBar(f"{scenario.name}/{scenario.controller.strategy}/{args.backend}", scenario.run.duration)
    outcome = run_scenario(scenario, args.backend, out, overwrite=args.overwrite, progress=bar)
    print(summary(outcome))
    return 1 if outcome.metrics.get("failed") else 0  # a run that needed a protective stop failed
