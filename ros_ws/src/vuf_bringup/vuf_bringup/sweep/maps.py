"""Robustness maps: heatmaps of chosen metrics over two grid keys, strategies side by side.

One PNG per (scenario, metric, value of any other swept key): one panel per strategy, one
colour scale for all panels (the strategies compare by colour), each cell labelled with its
value, failed runs drawn grey with a cross. An axis whose values are log-spaced (even steps in
log, not in value) is drawn on a log scale with cells centred on the values; an evenly spaced
one on a linear scale; anything else (strings, uneven values) as equal cells. maps/maps.md
lists the images and, per strategy, the worst cell of each map.
"""
from __future__ import annotations

import itertools
import re
from pathlib import Path
from typing import Any, Dict, List, Optional, Sequence, Tuple

import numpy as np

from . import bounds
from .grid import SCENARIO_KEY
from .tables import Metric, metric_keys, parse_metric, read_records

STRATEGY_KEY = "controller.strategy"
DEFAULT_METRICS = ("abs(force.steady_state_error_N)", "force.rms_error_N", "force.overshoot_N",
                   "force.samples_out_of_contact", "force.peak_force_N")


def parse_axes(text: str, keys: Sequence[str]) -> Tuple[str, str]:
    axes = [k.strip() for k in text.split(",") if k.strip()]
    if len(axes) != 2 or axes[0] == axes[1]:
        raise ValueError(f"--map {text!r}: expected two different grid keys KEY1,KEY2")
    for key in axes:
        if key not in keys:
            raise ValueError(f"--map {text!r}: {key!r} is not a grid key of this sweep; its keys are {list(keys)}")
    return axes[0], axes[1]


def _grid_value(record: Dict[str, Any], key: str) -> Any:
    if key == SCENARIO_KEY:
        return (record.get("grid") or {}).get(key, record["scenario"])
    if key == STRATEGY_KEY:
        return record["resolved"]["controller"]["strategy"]
    return (record.get("grid") or {}).get(key)


def _numeric(values: Sequence[Any]) -> bool:
    return all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in values)


def spacing(values: Sequence[Any]) -> str:
    """'log', 'linear' or 'categorical' for sorted unique axis values."""
    if not _numeric(values) or len(values) < 2:
        return "categorical"
    v = np.asarray(values, dtype=float)
    steps = np.diff(v)
    even = np.allclose(steps, steps.mean(), rtol=0.02)
    if np.all(v > 0) and len(v) >= 3:
        log_steps = np.diff(np.log(v))
        if np.allclose(log_steps, log_steps.mean(), rtol=0.02) and not even:
            return "log"
    return "linear" if even else "categorical"


def cell_edges(values: Sequence[Any], kind: str) -> np.ndarray:
    if kind == "categorical":
        return np.arange(len(values) + 1) - 0.5
    v = np.log(np.asarray(values, float)) if kind == "log" else np.asarray(values, float)
    mid = (v[1:] + v[:-1]) / 2 if len(v) > 1 else np.array([])
    first = v[0] - (mid[0] - v[0] if len(mid) else 0.5)
    last = v[-1] + (v[-1] - mid[-1] if len(mid) else 0.5)
    edges = np.concatenate([[first], mid, [last]])
    return np.exp(edges) if kind == "log" else edges


def _axis_values(records, key) -> List[Any]:
    values = list(dict.fromkeys(_grid_value(r, key) for r in records))
    return sorted(values) if _numeric(values) else values


def draw_maps(sweep_dir: Path, axes: Tuple[str, str], metrics_text: Optional[str] = None,
              out_dir: Optional[Path] = None) -> List[Path]:
    """Draw the maps of a finished sweep's records; returns the PNG paths (and writes maps.md and
    bounds.md, DESIGN §10's bounds counted per strategy and scenario)."""
    import matplotlib

    matplotlib.use("Agg")
    records = read_records(sweep_dir)
    if not records:
        raise ValueError(f"{sweep_dir}: the sweep has no records to map")
    keys = list(dict.fromkeys(k for r in records for k in (r.get("grid") or {})))
    parse_axes(",".join(axes), keys + [SCENARIO_KEY, STRATEGY_KEY])
    known = metric_keys(records)
    if metrics_text:
        metrics = [parse_metric(m, known) for m in _split_metrics(metrics_text)]
    else:
        metrics = [parse_metric(m, known) for m in DEFAULT_METRICS
                   if parse_metric_or_none(m, known) is not None]
    out_dir = Path(out_dir or Path(sweep_dir) / "maps")
    out_dir.mkdir(parents=True, exist_ok=True)
    facet_keys = [k for k in (SCENARIO_KEY, STRATEGY_KEY) if k not in axes]
    rest_keys = [k for k in keys if k not in axes and k not in facet_keys
                 and len(_axis_values(records, k)) > 1]
    scenarios = _axis_values(records, SCENARIO_KEY) if SCENARIO_KEY in facet_keys else [None]
    strategies = _axis_values(records, STRATEGY_KEY) if STRATEGY_KEY in facet_keys else [None]
    paths, notes = [], []
    for scenario in scenarios:
        for rest in itertools.product(*[_axis_values(records, k) for k in rest_keys]):
            chosen = [r for r in records if (scenario is None or _grid_value(r, SCENARIO_KEY) == scenario)
                      and all(_grid_value(r, k) == v for k, v in zip(rest_keys, rest))]
            suffix = "".join(f"-{k.rsplit('.', 1)[-1]}={v}" for k, v in zip(rest_keys, rest))
            for metric in metrics:
                name = _slug(f"{scenario or 'all'}-{metric.slug}{suffix}") + ".png"
                title = f"{scenario + ': ' if scenario else ''}{metric.label}" + suffix.replace("-", "  ")
                worst = _figure(chosen, axes, strategies, metric, title, out_dir / name)
                paths.append(out_dir / name)
                notes.append((name, title, worst))
    _write_index(out_dir, notes)
    (out_dir / "bounds.md").write_text("# DESIGN §10's force-tracking bounds\n\n"
                                       + " ".join(bounds.__doc__.split("\n\n")[1].split()) + "\n\n"
                                       + bounds.bounds_table(records))
    return paths


def _split_metrics(text: str) -> List[str]:
    """'abs(a),b' -> ['abs(a)', 'b'] (commas inside parentheses do not split)."""
    return [m.strip() for m in re.findall(r"[^,(]+(?:\([^)]*\))?", text) if m.strip()]


def parse_metric_or_none(text: str, known) -> Optional[Metric]:
    try:
        return parse_metric(text, known)
    except ValueError:
        return None


def _slug(text: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.=-]+", "_", text)


def _figure(records, axes, strategies, metric: Metric, title: str, path: Path) -> Dict[str, Optional[float]]:
    import matplotlib.pyplot as plt
    from matplotlib.colors import Normalize

    xs, ys = _axis_values(records, axes[0]), _axis_values(records, axes[1])
    kx, ky = spacing(xs), spacing(ys)
    ex, ey = cell_edges(xs, kx), cell_edges(ys, ky)
    grids, failed = {}, {}
    for strategy in strategies:
        z = np.full((len(ys), len(xs)), np.nan)
        bad = np.zeros_like(z, dtype=bool)
        for r in records:
            if strategy is not None and _grid_value(r, STRATEGY_KEY) != strategy:
                continue
            i, j = ys.index(_grid_value(r, axes[1])), xs.index(_grid_value(r, axes[0]))
            value = metric.value(r.get("metrics")) if r["status"] == "ok" else None
            bad[i, j] = r["status"] != "ok"
            z[i, j] = np.nan if value is None else value
        grids[strategy], failed[strategy] = z, bad
    finite = np.concatenate([g[np.isfinite(g)] for g in grids.values()])
    lo, hi = (float(finite.min()), float(finite.max())) if finite.size else (0.0, 1.0)
    norm = Normalize(lo, hi if hi > lo else lo + 1e-12)
    n = len(strategies)
    fig, panels = plt.subplots(1, n, figsize=(1.2 + 3.6 * n, 3.6), sharey=True, squeeze=False, layout="constrained")
    mesh = None
    for ax, strategy in zip(panels[0], strategies):
        z = grids[strategy]
        cmap = plt.get_cmap("viridis").with_extremes(bad="#d0d0d0")
        mesh = ax.pcolormesh(ex, ey, np.ma.masked_invalid(z), cmap=cmap, norm=norm, edgecolors="white", linewidth=0.5)
        cx = np.asarray(xs, float) if kx != "categorical" else np.arange(len(xs))
        cy = np.asarray(ys, float) if ky != "categorical" else np.arange(len(ys))
        for i, j in itertools.product(range(len(ys)), range(len(xs))):
            text = "×" if failed[strategy][i, j] else ("—" if not np.isfinite(z[i, j]) else f"{z[i, j]:.3g}")
            light = np.isfinite(z[i, j]) and norm(z[i, j]) < 0.55
            ax.text(cx[j], cy[i], text, ha="center", va="center", fontsize=7, color="white" if light else "black")
        _axis(ax.xaxis, ax.set_xscale, kx, xs)
        _axis(ax.yaxis, ax.set_yscale, ky, ys)
        ax.set_xlabel(axes[0])
        ax.set_title(strategy if strategy is not None else "")
    panels[0][0].set_ylabel(axes[1])
    fig.colorbar(mesh, ax=list(panels[0]), label=metric.label)
    fig.suptitle(title)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return {str(s): (float(np.nanmax(g)) if np.isfinite(g).any() else None) for s, g in grids.items()}


def _axis(axis, set_scale, kind: str, values) -> None:
    from matplotlib.ticker import FixedLocator, NullLocator

    if kind == "log":
        set_scale("log")
    positions = list(range(len(values))) if kind == "categorical" else [float(v) for v in values]
    axis.set_major_locator(FixedLocator(positions))
    axis.set_minor_locator(NullLocator())
    axis.set_ticklabels([f"{v:g}" if isinstance(v, float) else str(v) for v in values])


def _write_index(out_dir: Path, notes) -> None:
    lines = ["# Robustness maps", "", "Worst (largest) cell of each map, per strategy; — where no run defined it.", ""]
    for name, title, worst in notes:
        lines += [f"## {title}", "", f"![{title}]({name})", "",
                  "| strategy | worst |", "|---|---|"]
        lines += [f"| {s} | {'—' if v is None else f'{v:.4g}'} |" for s, v in worst.items()]
        lines.append("")
    (out_dir / "maps.md").write_text("\n".join(lines))
