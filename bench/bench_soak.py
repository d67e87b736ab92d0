"""Real-time soak of the node graph (DESIGN §10 "10-minute real-time run: RSS growth <= 5 MB";
"real-time mode at 500 Hz: >= 99.9 % of steps get their torque in time"; "0 messages lost").

Runs a scenario through the real graph (four processes, `vuf run`'s orchestrator) in real-time
mode for --minutes of sim (= wall) time, samples every node's resident set size from /proc
every --sample-s seconds, and prints one JSON line: RSS at warm-up end and at the end, growth
and peak per node; messages recorded per topic against the steps arm_sim took (losses);
arm_sim's deadline misses (steps whose torque did not answer that very state before the next
tick) and missed commands (no torque at all), from its final /diagnostics report.

    python bench/bench_soak.py --minutes 10 [--scenario plane] [--strategy vuf_mraic] [--set KEY=VALUE] [--keep DIR]

The tool presses in place (task.speed = 0 unless --set overrides it), as in the earlier rows of
docs/benchmarks.md; the reference now holds at the end of its path (0.5 m), so the scenarios'
2 cm/s no longer drives the arm out of its workspace after ~45 s. arm_sim's protective stops
(a command timeout stops the arm for the rest of the soak) and overloaded 1 s windows are
reported from its final /diagnostics.
"""
from __future__ import annotations

import argparse
import json
import platform
import shutil
import sys
import tempfile
import time
from pathlib import Path
from typing import Dict, List

from vuf_bringup import scenario as scenarios
from vuf_bringup.bag import BagReader
from vuf_bringup.orchestrator import STEPPED_TOPICS, GraphRun
from vuf_msgs_py import topics

RSS_TARGET_MB = 5.0
IN_TIME_TARGET = 0.999


def rss_mb(pid: int) -> float:
    """Resident set size of a process in MB (VmRSS), NaN once it is gone."""
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024.0
    except (FileNotFoundError, ProcessLookupError):
        pass
    return float("nan")


class Sampler:
    """The progress callback of the run: samples RSS of every node every `every` s of wall time."""

    def __init__(self, run: GraphRun, every: float) -> None:
        self.run, self.every = run, every
        self.samples: List[tuple] = []  # (wall s since start, sim s, {node: MB})
        self.start = time.monotonic()
        self.last = -1e9

    def __call__(self, sim_s: float) -> None:
        now = time.monotonic()
        if now - self.last < self.every or not self.run.processes:
            return
        self.last = now
        self.samples.append((now - self.start, sim_s,
                             {name: rss_mb(proc.pid) for name, proc in self.run.processes.items()}))


def diagnostics(bag: Path):
    """(arm_sim's final report values, {node: [messages of its non-OK reports]})."""
    values: Dict[str, str] = {}
    events: Dict[str, List[str]] = {}
    for message in BagReader(bag).messages(topics=[topics.DIAGNOSTICS]):
        for status in message.decoded.status:
            if status.name == "arm_sim":
                values = {kv.key: kv.value for kv in status.values}
            elif status.level != bytes([0]):
                events.setdefault(status.name, []).append(status.message)
    return values, events


def rss_summary(samples: List[tuple], warmup_s: float) -> Dict[str, Dict[str, float]]:
    settled = [s for s in samples if s[0] >= warmup_s] or samples
    out = {}
    for name in settled[0][2]:
        series = [s[2][name] for s in settled if s[2][name] == s[2][name]]  # NaN: process gone
        if not series:
            continue
        out[name] = {"start_mb": round(series[0], 2), "end_mb": round(series[-1], 2),
                     "growth_mb": round(series[-1] - series[0], 2), "peak_mb": round(max(series), 2)}
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--minutes", type=float, default=10.0, help="run length (sim = wall time in real-time mode)")
    parser.add_argument("--scenario", default="plane")
    parser.add_argument("--strategy", default=None, help="impedance strategy (default: the scenario's)")
    parser.add_argument("--sample-s", type=float, default=5.0, help="RSS sampling period (wall s)")
    parser.add_argument("--warmup-s", type=float, default=30.0, help="RSS growth is measured from this wall time on")
    parser.add_argument("--set", dest="overrides", action="append", default=[], metavar="SECTION.KEY=VALUE",
                        help="scenario override (repeatable); default task.speed=0.0")
    parser.add_argument("--keep", type=Path, help="keep the run directory (bag, params) here")
    args = parser.parse_args()
    duration = args.minutes * 60.0
    sc = scenarios.load(args.scenario, ["mode=realtime", "task.speed=0.0", *args.overrides], strategy=args.strategy,
                        duration=duration)
    out_dir = args.keep or Path(tempfile.mkdtemp(prefix="vuf-soak-"))
    run = GraphRun(sc, out_dir)
    sampler = Sampler(run, args.sample_s)
    run.progress = sampler
    started = time.monotonic()
    try:
        result = run.run()
        wall = time.monotonic() - started
        report, events = diagnostics(result.bag_dir)
        steps = int(report.get("step", result.steps))
        in_time = int(report.get("in_time", 0))
        counts = result.counts
        losses = {name: steps - int(counts.get(name, 0)) for name in STEPPED_TOPICS}
        rss = rss_summary(sampler.samples, min(args.warmup_s, duration / 4.0))
        print(json.dumps({
            "bench": "bench_soak", "scenario": sc.name, "strategy": sc.controller.strategy, "mode": "realtime",
            "speed_m_s": sc.task.speed,
            "minutes": args.minutes, "dt": sc.run.dt, "wall_time_s": round(wall, 1), "steps": steps,
            "in_time_fraction": round(in_time / steps, 5) if steps else None,
            "deadline_misses": steps - in_time, "missed_commands": int(report.get("missed_commands", -1)),
            "refused_commands": int(report.get("refused_commands", -1)),
            "protective_stops": int(report.get("protective_stops", -1)),
            "protective_stop": report.get("protective_stop", ""),
            "overloaded_windows": int(report.get("overloaded_windows", -1)), "windows": int(report.get("windows", -1)),
            "scheduling": report.get("scheduling", ""),
            "recorded": {name: int(counts.get(name, 0)) for name in STEPPED_TOPICS},
            "lost_vs_steps": losses, "rss": rss, "rss_samples": len(sampler.samples),
            "max_rss_growth_mb": max((v["growth_mb"] for v in rss.values()), default=None),
            "safety_reports": {name: {"count": len(texts), "first": texts[0][:160]} for name, texts in events.items()},
            "targets": {"rss_growth_mb": RSS_TARGET_MB, "in_time_fraction": IN_TIME_TARGET, "lost": 0},
            "python": platform.python_version(), "machine": platform.machine(),
        }))
    finally:
        if args.keep is None:
            shutil.rmtree(out_dir, ignore_errors=True)


if __name__ == "__main__":
    sys.exit(main())
