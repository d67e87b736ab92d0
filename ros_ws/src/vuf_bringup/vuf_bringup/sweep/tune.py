"""`vuf tune`: an Optuna study whose trials run on the sweep engine.

Each trial is one set of values for the `--space` keys, run on every scenario named; its value
is the objective metric (a metric expression, see tables.py) of those runs, their mean or max.
Runs are filed in OUT/runs like a sweep's, so a trial that repeats a point costs nothing. The
study lives in OUT/study.db (Optuna's RDB storage on SQLite): the same command again continues
it up to `--trials` trials in all; trials an interrupted invocation left running are run again.
The first trial of a new study is the scenario's own values (where they lie in the space), so
the best trial is never worse than the starting point. After every batch of trials: best.yaml
(the first scenario with the best values: `vuf run OUT/best.yaml --backend BACKEND` reproduces
the best trial), best-<scenario>.yaml for the others, best.json, trials.csv and history.png.
"""
from __future__ import annotations

import csv
import io
import json
import math
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Dict, List, Optional, Sequence, Tuple

import yaml

from .. import scenario as scenarios
from ..runner import run_metrics
from .grid import RunSpec, expand
from .store import RunStore

STUDY = "vuf-tune"


@dataclass(frozen=True)
class Dimension:
    """One `--space` entry: key=LO:HI[:log] (float, or int where the parameter is an integer) or key=A,B,C."""

    key: str
    kind: str                 # float | int | categorical
    low: Any = None
    high: Any = None
    log: bool = False
    choices: Tuple[Any, ...] = ()

    def suggest(self, trial) -> Any:
        if self.kind == "categorical":
            return trial.suggest_categorical(self.key, list(self.choices))
        if self.kind == "int":
            return trial.suggest_int(self.key, self.low, self.high, log=self.log)
        return trial.suggest_float(self.key, self.low, self.high, log=self.log)

    def contains(self, value: Any) -> bool:
        if self.kind == "categorical":
            return value in self.choices
        return isinstance(value, (int, float)) and self.low <= value <= self.high


def _text(value: Any) -> str:
    """A value as --set text that parses back to the same value."""
    return repr(value) if isinstance(value, float) else json.dumps(value) if isinstance(value, bool) else str(value)


def parse_space(entries: Sequence[str], current: Dict[str, Any]) -> List[Dimension]:
    """`current`: the first scenario's resolved values ({'controller.d': 40.0, ...}) for types."""
    dims: List[Dimension] = []
    for entry in entries:
        key, sep, text = entry.partition("=")
        key, text = key.strip(), text.strip()
        if not sep or not key or not text:
            raise ValueError(f"--space {entry!r}: expected section.key=LO:HI[:log] or section.key=A,B,C")
        if key not in current:
            raise ValueError(f"--space {entry!r}: unknown key {key!r}; scenario keys are {sorted(current)}")
        if key in (d.key for d in dims):
            raise ValueError(f"--space {key}: given twice")
        if ":" in text:
            parts = text.split(":")
            if len(parts) not in (2, 3) or (len(parts) == 3 and parts[2] != "log"):
                raise ValueError(f"--space {entry!r}: expected LO:HI or LO:HI:log")
            try:
                low, high = (scenarios.parse_override(f"{key}={p}")[1] for p in parts[:2])
                low, high = float(low), float(high)
            except (TypeError, ValueError):
                raise ValueError(f"--space {entry!r}: LO and HI must be numbers") from None
            if not low < high or (len(parts) == 3 and low <= 0):
                raise ValueError(f"--space {entry!r}: expected LO < HI" + (" and LO > 0 for log" if len(parts) == 3 else ""))
            is_int = isinstance(current[key], int) and not isinstance(current[key], bool)
            if is_int and not (low.is_integer() and high.is_integer()):
                raise ValueError(f"--space {entry!r}: {key} is an integer; give integer bounds")
            dims.append(Dimension(key, "int" if is_int else "float", int(low) if is_int else low,
                                  int(high) if is_int else high, log=len(parts) == 3))
        else:
            choices = tuple(scenarios.parse_override(f"{key}={c.strip()}")[1] for c in text.split(",") if c.strip())
            if len(choices) < 2 or len(set(map(repr, choices))) != len(choices):
                raise ValueError(f"--space {entry!r}: expected two or more different values")
            dims.append(Dimension(key, "categorical", choices=choices))
    if not dims:
        raise ValueError("vuf tune needs at least one --space section.key=LO:HI")
    return dims


def flat_scenario(resolved: Dict[str, Any]) -> Dict[str, Any]:
    return {(f"{k}.{kk}" if isinstance(v, dict) else k): vv
            for k, v in resolved.items() for kk, vv in (v.items() if isinstance(v, dict) else [(None, v)])}


def known_metric_keys(resolved: Dict[str, Any], backend: str) -> List[str]:
    """Every key a run's metrics.json has, from the metrics of a two-sample trace (no run needed)."""
    from .tables import flatten

    sc = scenarios.from_dict(resolved)
    metrics = run_metrics(sc, backend, {"t": [0.0, sc.run.dt], "force": [0.0, 1.0]}, 1.0)
    return list(flatten({**metrics, "recorder_lost": {}}))


def trial_specs(names, dims, params: Dict[str, Any], base, strategy, duration, backend) -> List[RunSpec]:
    grid = [(d.key, [_text(params[d.key])]) for d in dims]
    return expand(names, grid, base, strategy, duration, backend, flag="--space")


def objective_value(values: Sequence[Optional[float]], aggregate: str) -> Optional[float]:
    if not values or any(v is None or not math.isfinite(v) for v in values):
        return None
    return max(values) if aggregate == "max" else sum(values) / len(values)


def best_yaml(resolved: Dict[str, Any], header: str) -> str:
    data = json.loads(json.dumps(resolved))
    data.get("controller", {}).pop("f_r", None)  # task.f_r is the one to set (vuf run refuses two that differ)
    return "".join(f"# {line}\n" for line in header.splitlines()) + yaml.safe_dump(data, sort_keys=False)


def trials_csv(study, dims: Sequence[Dimension]) -> str:
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(["trial", "state", "value"] + [d.key for d in dims] + ["start", "error"])
    for t in study.trials:
        writer.writerow([t.number, t.state.name, "" if t.value is None else repr(t.value)]
                        + [_text(t.params[d.key]) if d.key in t.params else "" for d in dims]
                        + [bool(t.user_attrs.get("start")), t.user_attrs.get("error", "")])
    return buffer.getvalue()


def history_png(study, path: Path, objective_label: str) -> Optional[Path]:
    """Optuna's optimisation-history plot (objective per trial, best so far)."""
    from optuna.trial import TrialState

    if not any(t.state == TrialState.COMPLETE for t in study.trials):
        return None
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from optuna.visualization.matplotlib import plot_optimization_history

    with warnings.catch_warnings():  # the matplotlib backend of optuna.visualization is marked experimental
        warnings.simplefilter("ignore")
        ax = plot_optimization_history(study, target_name=objective_label)
    ax.set_title(f"vuf tune: {objective_label} per trial")
    ax.figure.set_size_inches(8, 4)
    ax.figure.savefig(path, dpi=110, bbox_inches="tight")
    plt.close(ax.figure)
    return path


def write_results(out: Path, study, dims, store: RunStore, objective_label: str, backend: str) -> List[Path]:
    from optuna.trial import TrialState

    out = Path(out)
    paths = [out / "trials.csv"]
    paths[0].write_text(trials_csv(study, dims))
    complete = [t for t in study.trials if t.state == TrialState.COMPLETE]
    if complete:
        best = study.best_trial
        start = next((t for t in study.trials if t.user_attrs.get("start")), None)
        records = [store.get(r) for r in best.user_attrs["runs"]]
        summary = {"trial": best.number, "objective": objective_label, "value": best.value,
                   "params": best.params, "trials_complete": len(complete), "trials": len(study.trials),
                   "start": None if start is None else {"trial": start.number, "params": start.params,
                                                        "value": start.value, "state": start.state.name},
                   "runs": {r["scenario"]: {"run": r["run"], "metrics": r["metrics"]} for r in records}}
        (out / "best.json").write_text(json.dumps(summary, indent=1) + "\n")
        paths.append(out / "best.json")
        for i, record in enumerate(records):
            name = "best.yaml" if i == 0 else f"best-{Path(record['scenario']).stem}.yaml"
            header = (f"vuf tune: best of {len(complete)} complete trials (trial {best.number}), "
                      f"{objective_label} = {best.value!r}\nreproduce: vuf run {out / name} --backend {backend}")
            (out / name).write_text(best_yaml(record["resolved"], header))
            paths.append(out / name)
    png = history_png(study, out / "history.png", objective_label)
    return paths + ([png] if png else [])


@dataclass
class TuneSetup:
    """What a study was started with; a study directory refuses a different setup."""

    scenarios: List[str]
    space: List[str]
    objective: str
    aggregate: str
    direction: str
    overrides: List[str]
    strategy: Optional[str]
    duration: Optional[float]
    backend: str

    def as_dict(self) -> Dict[str, Any]:
        return dict(self.__dict__)


def open_study(out: Path, setup: TuneSetup, seed: int):
    import optuna

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    out.mkdir(parents=True, exist_ok=True)
    storage = f"sqlite:///{(out / 'study.db').resolve()}"
    existing = optuna.study.get_all_study_names(storage)
    if existing:
        old = optuna.load_study(study_name=STUDY, storage=storage).user_attrs.get("setup", {})
        changed = sorted(k for k, v in setup.as_dict().items() if old.get(k) != v)
        if changed:
            raise ValueError(f"{out} holds a study started with a different {', '.join(changed)} "
                             f"({', '.join(f'{k}={old.get(k)!r}' for k in changed)}); use another --out")
    done = len(optuna.load_study(study_name=STUDY, storage=storage).trials) if existing else 0
    sampler = optuna.samplers.TPESampler(seed=seed + done)  # a resumed study does not replay its first draws
    study = optuna.create_study(storage=storage, study_name=STUDY, direction=setup.direction, sampler=sampler,
                                load_if_exists=True)
    if not existing:
        study.set_user_attr("setup", setup.as_dict())
    return study


def tune(out: Path, setup: TuneSetup, dims: Sequence[Dimension], trials: int, engine, batch: int,
         seed: int = 0, say=print) -> Tuple[Any, List[Path]]:
    """Run the study up to `trials` trials; returns (study, written paths)."""
    from optuna.trial import TrialState

    from .engine import Progress, run_all
    from .tables import parse_metric

    names, backend = setup.scenarios, setup.backend
    first = trial_specs(names, [], {}, setup.overrides, setup.strategy, setup.duration, backend)[0]
    metric = parse_metric(setup.objective, known_metric_keys(first.resolved, backend))
    study = open_study(out, setup, seed)
    store = RunStore(out)
    current = flat_scenario(first.resolved)
    for stale in [t for t in study.trials if t.state == TrialState.RUNNING]:  # left by an interrupted invocation
        study.enqueue_trial(stale.params, user_attrs=dict(stale.user_attrs))
        study.tell(stale.number, state=TrialState.FAIL)
        study.set_user_attr(f"rerun_{stale.number}", True)
    if not study.trials:
        start = {d.key: current[d.key] for d in dims}
        outside = [k for d in dims for k in [d.key] if not d.contains(start[k])]
        if outside:
            say(f"tune: the scenario's own {outside} lie outside the space: no starting-point trial")
        else:
            study.enqueue_trial(start, user_attrs={"start": True})
    def finished() -> int:  # trials ended for good (an interrupted one that is run again does not count)
        return sum(t.state in (TrialState.COMPLETE, TrialState.FAIL) and not study.user_attrs.get(f"rerun_{t.number}")
                   for t in study.trials)

    say(f"tune: {metric.label} ({setup.aggregate} over {', '.join(names)}), {setup.direction}; "
        f"{finished()} of {trials} trials done")
    paths: List[Path] = []
    while finished() < trials:
        asked = [study.ask() for _ in range(min(batch, trials - finished()))]
        plans = []
        for trial in asked:
            params = {d.key: d.suggest(trial) for d in dims}
            specs = trial_specs(names, dims, params, setup.overrides, setup.strategy, setup.duration, backend)
            trial.set_user_attr("runs", [s.run_id for s in specs])
            plans.append((trial, params, specs))
        unique = list({s.run_id: s for _, _, specs in plans for s in specs}.values())
        records = run_all(unique, store, engine, False, Progress(stream=io.StringIO()))
        for trial, params, specs in plans:
            runs = [records[s.run_id] for s in specs]
            value = objective_value([metric.value(r["metrics"]) if r["status"] == "ok" else None for r in runs],
                                    setup.aggregate)
            shown = " ".join(f"{k.rsplit('.', 1)[-1]}={_text(v)}" for k, v in params.items())
            if value is None:
                errors = "; ".join(f"{r['scenario']}: " + (r["error"] or f"{metric.label} undefined (run too short?)")
                                   for r in runs if r["status"] != "ok" or metric.value(r["metrics"]) is None)
                trial.set_user_attr("error", errors)
                study.tell(trial, state=TrialState.FAIL)
                say(f"[{finished()}/{trials}] trial {trial.number} {shown}: failed ({errors})")
            else:
                study.tell(trial, value)
                best = study.best_trial
                say(f"[{finished()}/{trials}] trial {trial.number} {shown}: {metric.label} = {value:.6g}  "
                    f"(best {best.value:.6g}, trial {best.number})")
        paths = write_results(out, study, dims, store, metric.label, backend)
    if not paths:
        paths = write_results(out, study, dims, store, metric.label, backend)
    return study, paths
