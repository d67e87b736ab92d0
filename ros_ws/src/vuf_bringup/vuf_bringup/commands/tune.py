"""`vuf tune SCENARIO --space controller.d=20:400 [--space KEY=LO:HI:log] [--space KEY=A,B]
--objective rms_error_N [--scenarios a,b,c] --trials N`: Optuna on the sweep engine.

The objective is a metric expression (`rms_error_N`, `abs(steady_state_error_N)`), averaged
(`--aggregate mean`, default) or maximised (`--aggregate max`) over the scenarios, minimised
unless `--direction maximize`. The study is kept in OUT/study.db: the same command continues
it. Best values: OUT/best.yaml, a scenario `vuf run` takes (see vuf_bringup.sweep.tune).
"""
from __future__ import annotations

import argparse
from pathlib import Path

from ..sweep.engine import Engine
from ..sweep.grid import scenario_list
from ..sweep.tune import TuneSetup, flat_scenario, parse_space, trial_specs, tune
from .sweep import add_engine_arguments, add_run_arguments


def register(parser: argparse.ArgumentParser) -> None:
    add_run_arguments(parser)
    parser.add_argument("--space", action="append", default=[], metavar="SECTION.KEY=LO:HI[:log]|A,B,...",
                        help="a parameter to tune and its range (repeatable)")
    parser.add_argument("--objective", default="rms_error_N", help="metric expression (default rms_error_N)")
    parser.add_argument("--aggregate", choices=("mean", "max"), default="mean", help="over the scenarios")
    parser.add_argument("--direction", choices=("minimize", "maximize"), default="minimize")
    parser.add_argument("--trials", type=int, default=20, help="trials in the study in all (default 20)")
    parser.add_argument("--batch", type=int, default=0,
                        help="trials run at once (default: as many as the workers can take)")
    parser.add_argument("--seed", type=int, default=0, help="sampler seed (default 0)")
    add_engine_arguments(parser)
    parser.add_argument("--out", type=Path, help="output directory (default out/tune-<scenario>)")
    parser.set_defaults(func=main)


def main(args) -> int:
    names = scenario_list(args.scenario, args.scenarios)
    if args.trials < 1:
        raise ValueError(f"--trials {args.trials}: expected 1 or more")
    setup = TuneSetup(names, list(args.space), args.objective, args.aggregate, args.direction, list(args.overrides),
                      args.strategy, args.duration, args.backend)
    base = trial_specs(names, [], {}, args.overrides, args.strategy, args.duration, args.backend)[0]
    dims = parse_space(args.space, flat_scenario(base.resolved))
    for d in dims:  # each bound or choice is a valid value for every scenario, before anything runs
        for value in ((d.low, d.high) if d.kind != "categorical" else d.choices):
            trial_specs(names, [d], {d.key: value}, args.overrides, args.strategy, args.duration, args.backend)
    out = args.out or Path("out") / f"tune-{Path(names[0]).stem}"
    with Engine(args.scheduler, args.workers, args.serial) as engine:
        batch = args.batch or (1 if args.serial else max(1, engine.workers // len(names)))
        try:
            study, paths = tune(out, setup, dims, args.trials, engine, batch, args.seed)
        except KeyboardInterrupt:
            print(f"tune interrupted: the study is kept in {out / 'study.db'}; run the same command to go on")
            return 130
    for path in paths:
        print(f"wrote {path}")
    complete = [t for t in study.trials if t.state.name == "COMPLETE"]
    if not complete:
        print("tune: no trial completed (see trials.csv)")
        return 1
    best = study.best_trial
    print(f"best: trial {best.number}, {args.objective} = {best.value:.6g}, "
          + " ".join(f"{k}={v!r}" for k, v in best.params.items()))
    print(f"run it: vuf run {out / 'best.yaml'} --backend {args.backend}")
    return 0
