"""Real-time factor of a 25 s scenario: the core backend (target >= 20; set-up included, in a
fresh process as `vuf run` does; then the same through the stage objects alone, without the
compiled stretches) and the node graph in lockstep (target >= 2, issue 14), as four processes and
composed in one (`vuf run --composed`), measured in one run so the ratios are meaningful. The
graph's figures are `vuf run`'s metrics.json figure: its wall time from the orchestrator's start
to the bag's close, the nodes' start-up included. One JSON line.

    python bench/bench_loop_rtf.py [--scenario incline] [--strategy vuf_mraic] [--duration 25]
"""
import argparse
import json
import platform
import tempfile
import time
from pathlib import Path

from vuf_bringup import scenario as scenarios
from vuf_bringup.core_backend import run_core
from vuf_bringup.orchestrator import GraphRun


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default="incline")
    parser.add_argument("--strategy", default="vuf_mraic")
    parser.add_argument("--duration", type=float, default=25.0)
    parser.add_argument("--skip-ros", action="store_true")
    args = parser.parse_args()
    sc = scenarios.load(args.scenario, strategy=args.strategy, duration=args.duration)
    out = {"bench": "loop_rtf", "scenario": sc.name, "strategy": args.strategy, "sim_s": args.duration,
           "machine": platform.node(), "python": platform.python_version()}
    with tempfile.TemporaryDirectory() as tmp:
        start = time.monotonic()
        core = run_core(sc, Path(tmp) / "core")
        out["core_wall_s"] = round(time.monotonic() - start, 3)
        out["core_rtf"] = round(args.duration / out["core_wall_s"], 3)
        out["core_us_per_step"] = round(out["core_wall_s"] / core.steps * 1e6, 1)
        out["core_fused_steps"] = core.fused_steps
        # the same run through the stage objects alone (run_core(fused=False)): the stretches' gain
        start = time.monotonic()
        run_core(sc, Path(tmp) / "objects", fused=False)
        out["core_objects_wall_s"] = round(time.monotonic() - start, 3)
        out["core_objects_rtf"] = round(args.duration / out["core_objects_wall_s"], 3)
        if not args.skip_ros:
            result = GraphRun(sc, Path(tmp) / "ros").run()
            out["ros_wall_s"] = round(result.wall_time_s, 3)  # includes start-up and drain
            out["ros_rtf"] = round(args.duration / result.wall_time_s, 3)
            out["ros_us_per_step"] = round(result.wall_time_s / result.steps * 1e6, 1)
            result = GraphRun(sc, Path(tmp) / "composed", composed=True).run()
            out["composed_wall_s"] = round(result.wall_time_s, 3)
            out["composed_rtf"] = round(args.duration / result.wall_time_s, 3)
            out["targets"] = {"core_rtf": 20, "ros_rtf": 2}
    print(json.dumps(out))


if __name__ == "__main__":
    main()
