"""One run, end to end: scenario → backend (core or ros) → bag → metrics.json and figures.

`vuf run`, `vuf compare` and `vuf paper` all go through `run_scenario`.
"""
from __future__ import annotations

import json
import shutil
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Dict, Optional

import yaml

from .analysis.figures import run_figures
from .analysis.guard_metrics import guard_metrics
from .analysis.metrics import health_metrics, peak_metrics, run_force_metrics
from .bag.reader import BagReader
from .bag.series import load_series
from .domain import Domain
from .scenario import Scenario

BACKENDS = ("core", "ros")


@dataclass
class RunOutcome:
    scenario: Scenario
    backend: str
    out_dir: Path
    bag_dir: Path
    metrics: Dict[str, Any]
    series: Dict[str, Any]
    domain: Optional[str] = None  # the ROS domain the graph ran in (ros backend), described


class ProgressBar:
    """A one-line progress bar on stderr in sim seconds (quiet when stderr is not a terminal,
    except for a line every 25 %). `note` (e.g. the ROS domain) goes with the first line."""

    def __init__(self, label: str, total_s: float, stream=None, note: str = "") -> None:
        self.label, self.total, self.stream = label, max(total_s, 1e-9), stream or sys.stderr
        self.note = note
        self.start = time.monotonic()
        self.tty = getattr(self.stream, "isatty", lambda: False)()
        self._quarter = -1

    def say(self, text: str) -> None:
        """A line of its own (e.g. that the kernels are being compiled), not the bar."""
        self.stream.write(f"{self.label}: {text}\n")
        self.stream.flush()

    def __call__(self, sim_s: float) -> None:
        if self.note:
            self.stream.write(f"{self.label}: {self.note}\n")
            self.note = ""
        frac = min(1.0, max(0.0, sim_s / self.total))
        wall = time.monotonic() - self.start
        rtf = sim_s / wall if wall > 0 else 0.0
        if self.tty:
            bar = "#" * int(frac * 30)
            self.stream.write(f"\r{self.label:<28} [{bar:<30}] {sim_s:6.2f}/{self.total:.2f} s sim  {rtf:5.1f}x real time")
            if frac >= 1.0:
                self.stream.write("\n")
            self.stream.flush()
        elif int(frac * 4) > self._quarter:
            self._quarter = int(frac * 4)
            self.stream.write(f"{self.label}: {frac * 100:3.0f} % ({sim_s:.2f}/{self.total:.2f} s sim, {rtf:.1f}x real time)\n")
            self.stream.flush()


def prepare_out_dir(out_dir: Path, overwrite: bool) -> Path:
    out_dir = Path(out_dir)
    if out_dir.exists() and any(out_dir.iterdir()):
        if not overwrite:
            raise FileExistsError(f"output directory {out_dir} is not empty; pass --overwrite to replace it")
        shutil.rmtree(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    return out_dir


def run_scenario(scenario: Scenario, backend: str, out_dir: Path, overwrite: bool = False,
                 progress: Optional[Callable[[float], None]] = None, figures: bool = True,
                 domain: Optional[Domain] = None, foxglove_port: Optional[int] = None,
                 composed: bool = False) -> RunOutcome:
    """domain (ros backend): the ROS domain to run the graph in (None: a free one of its own);
    foxglove_port: serve the running graph to Foxglove on it; composed: the graph's four nodes
    in one process (lockstep only)."""
    if backend not in BACKENDS:
        raise ValueError(f"unknown backend {backend!r}: expected one of {list(BACKENDS)}")
    if composed and backend != "ros":
        raise ValueError("composed: the node graph's nodes in one process; it needs the ros backend")
    out_dir = prepare_out_dir(out_dir, overwrite)
    from .precompile import ensure_compiled

    # a cold cache is compiled here, said on the progress line, not inside the timed run (or in
    # each node process at once)
    ensure_compiled(progress.say if isinstance(progress, ProgressBar) else None)
    (out_dir / "scenario.yaml").write_text(yaml.safe_dump(scenario.to_dict(), sort_keys=False))
    if backend == "core":
        from .core_backend import run_core

        result = run_core(scenario, out_dir, progress)
    else:
        from .orchestrator import GraphRun

        where = {} if domain is None else {"domain_id": domain.id, "join": not domain.isolated}
        result = GraphRun(scenario, out_dir, progress, foxglove_port=foxglove_port, composed=composed, **where).run()
    series = load_series(result.bag_dir)
    metrics = run_metrics(scenario, backend, series, result.wall_time_s)
    metrics["recorder_lost"] = dict(getattr(result, "lost", {}) or {})
    if backend == "ros":
        metrics["graph"] = "composed" if composed else "processes"
    mode = scenario.run.mode if backend == "ros" else "core"
    metrics.update(health_metrics(arm_sim_report(result.bag_dir), mode))
    (out_dir / "metrics.json").write_text(json.dumps(metrics, indent=2) + "\n")
    if figures:
        run_figures(series, scenario.task.f_r, scenario.name, scenario.controller.strategy, out_dir)
    where = None
    if backend == "ros":
        where = domain.describe() if domain is not None else f"ROS_DOMAIN_ID {result.domain_id} (a free one)"
    return RunOutcome(scenario, backend, out_dir, result.bag_dir, metrics, series, where)


def arm_sim_report(bag_dir: Path) -> Dict[str, str]:
    """The values of arm_sim's last /diagnostics status in the bag ({} if it has none)."""
    from vuf_msgs_py import topics

    values: Dict[str, str] = {}
    for msg in BagReader(bag_dir).messages([topics.DIAGNOSTICS], decode=True):
        for status in msg.decoded.status:
            if status.name == "arm_sim":
                values = {kv.key: kv.value for kv in status.values}
    return values


def run_metrics(scenario: Scenario, backend: str, series: Dict[str, Any], wall_time_s: float) -> Dict[str, Any]:
    from vuf_description.arms import arm

    computed = run_force_metrics(series, scenario.task.f_r)
    computed.update(peak_metrics(series, arm(scenario.plant.arm).velocity_limits))
    return {"scenario": scenario.name, "strategy": scenario.controller.strategy, "backend": backend,
            "arm": scenario.plant.arm, "surface": scenario.environment.surface, "f_r_N": scenario.task.f_r,
            "dt": scenario.run.dt, "duration_s": scenario.run.duration, "wall_time_s": round(wall_time_s, 3),
            "real_time_factor": round(scenario.run.duration / wall_time_s, 3) if wall_time_s > 0 else None,
            **computed, "guard": guard_metrics(series, scenario.controller)}


def guard_line(g: Optional[Dict[str, Any]]) -> str:
    if not g:
        return "n/a"
    applied = "" if g["applied_violations"] is None else f", {g['applied_violations']} applied"
    if g["mode"] == "off":
        return f"off (fixed d, k){applied}"
    return f"{g['mode']}: {g['violations']} of {g['steps']} steps proposed a violation{applied}"


def summary(outcome: RunOutcome) -> str:
    m, f = outcome.metrics, outcome.metrics["force"]

    def num(v, unit="", fmt="{:.4f}", none="n/a (run too short)"):
        return none if v is None else fmt.format(v) + unit

    graph = " (composed: one process)" if m.get("graph") == "composed" else ""
    lines = [f"scenario {m['scenario']}  strategy {m['strategy']}  backend {m['backend']}{graph}",
             f"  {m['duration_s']:.2f} s sim in {m['wall_time_s']:.2f} s wall ({num(m['real_time_factor'], 'x', '{:.1f}')})",
             f"  force source          {m.get('force_source', '/ft_sensor/wrench')}"
             + ("  (true contact force)" if m.get("force_measured") else ""),
             f"  contact at            {num(m.get('contact_time_s'), ' s', '{:.3f}', 'never')}",
             f"  steady-state error    {num(f['steady_state_error_N'], ' N')}",
             f"  rms error (t>c+2s)    {num(f['rms_error_N'], ' N')}",
             f"  max |error| (t>c+2s)  {num(f['max_abs_error_N'], ' N')}",
             f"  overshoot             {num(f['overshoot_N'], ' N')}",
             f"  settling time         {num(f['settling_time_s'], ' s', '{:.3f}', 'never')}",
             *([f"  as measured (sensor)  steady-state error {num(m['force_measured']['steady_state_error_N'], ' N')}, "
                f"rms {num(m['force_measured']['rms_error_N'], ' N')}"] if m.get("force_measured") else []),
             f"  guard (Sec. 3.3)      {guard_line(m.get('guard'))}",
             *([f"  domain   {outcome.domain}"] if outcome.domain else []),
             f"  peak force            {num(f['peak_force_N'], ' N', '{:.2f}', 'n/a')}",
             *_health_lines(m),
             f"  recorder {'lost ' + str(m['recorder_lost']) if m.get('recorder_lost') else 'lost nothing'}",
             f"  bag      {outcome.bag_dir}",
             f"  metrics  {outcome.out_dir / 'metrics.json'}",
             f"  figures  {', '.join(sorted(p.name for p in outcome.out_dir.glob('*.png')))}"]
    return "\n".join(lines)


def _health_lines(m: Dict[str, Any]) -> list:
    """Protective stops and, in real time, whether the graph kept up: loud when not."""
    lines = []
    rt = m.get("realtime")
    if rt:
        share = f"{rt['in_time_share'] * 100:.2f} % of steps got their torque in time, " \
                f"{rt['missed_commands']} missed commands, {rt['overrun_steps']} steps given up ({rt['scheduling']})"
        if rt["overloaded"]:
            lines.append(f"  OVERLOADED            the graph did not keep up: {share}; "
                         f"{rt['overloaded_windows']} of {rt['windows']} 1 s windows under 99 % in time")
        else:
            lines.append(f"  real time             {share}")
    stops = m.get("protective_stops")
    if stops:
        lines.append(f"  PROTECTIVE STOPS      {stops}: {m.get('protective_stop_reason', '')}  -> RUN FAILED")
    elif stops is None:
        lines.append(f"  RUN FAILED            {m.get('failure', '')}")
    else:
        lines.append("  protective stops      0")
    return lines
