"""PNG figures of runs, like the paper's Figs 13-18: force f and f_r over time, tool x against
the surface x_e, and the impedance parameters d(t), k(t); plus an overlay of several runs.

Figures are drawn on matplotlib's Agg canvas directly (no pyplot, no global backend state), so
they render headless and from any thread. Inputs are `load_series` dicts.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any, Dict, List, Mapping, Optional, Sequence, Union

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

PathLike = Union[str, Path]
DPI = 120


@dataclass(frozen=True)
class Run:
    """One run to overlay: its series, desired force and names."""

    series: Mapping[str, Any]
    f_r: Union[float, np.ndarray]
    scenario: str
    strategy: str
    label: Optional[str] = None


def _figure(rows: int = 1, height: float = 3.6) -> Figure:
    fig = Figure(figsize=(8.0, height * rows), dpi=DPI, layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def save_png(fig: Figure, path: PathLike) -> Path:
    """Write `fig` as PNG (parent directories created)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, format="png")
    return path


def _title(what: str, scenario: str, strategy: str) -> str:
    return f"{what} — scenario {scenario}, strategy {strategy}"


def _array(series: Mapping[str, Any], key: str) -> np.ndarray:
    return np.asarray(series.get(key, []), dtype=float)


def _reference(t: np.ndarray, f_r: Union[float, np.ndarray]) -> np.ndarray:
    return np.full(t.shape, float(f_r)) if np.ndim(f_r) == 0 else np.asarray(f_r, dtype=float)


def contact_force(series: Mapping[str, Any]):
    """(t, f) of the true contact force (/contact/wrench), or of the sensor's reading for a bag
    from before issue 18 that has no true force: what overlays and the paper figures compare."""
    true_t = _array(series, "contact_t")
    if true_t.size:
        return true_t, _array(series, "force_true")
    return _array(series, "t"), _array(series, "force")


def _no_data(ax, what: str) -> None:
    ax.text(0.5, 0.5, f"no {what} in this bag", ha="center", va="center", transform=ax.transAxes)


def plot_force(series: Mapping[str, Any], f_r: Union[float, np.ndarray], scenario: str,
               strategy: str) -> Figure:
    """Contact force f over time: the true one (/contact/wrench), the sensor's reading
    (/ft_sensor/wrench: bias, tool weight, noise) and the desired force f_r."""
    fig = _figure()
    ax = fig.add_subplot()
    t, f = _array(series, "t"), _array(series, "force")
    true_t, true_f = _array(series, "contact_t"), _array(series, "force_true")
    if true_t.size:
        ax.plot(true_t, true_f, label="f (true contact)", color="tab:green", linewidth=1.6)
    if t.size:
        ax.plot(t, f, label="f (measured)", color="tab:blue", linewidth=1.0)
        ax.plot(t, _reference(t, f_r), label="f_r (desired)", color="tab:red", linestyle="--", linewidth=1.0)
        ax.legend(loc="lower right")
    else:
        _no_data(ax, "force")
    ax.set_xlabel("time t [s]")
    ax.set_ylabel("force [N]")
    ax.set_title(_title("Force tracking", scenario, strategy))
    ax.grid(True, alpha=0.3)
    return fig


def plot_position(series: Mapping[str, Any], scenario: str, strategy: str) -> Figure:
    """Tool position x against the surface x_e over time (pressing is x beyond x_e)."""
    fig = _figure()
    ax = fig.add_subplot()
    ee_t, ee_x = _array(series, "ee_t"), _array(series, "ee_x")
    s_t, x_e = _array(series, "surface_t"), _array(series, "x_e")
    if ee_t.size:
        ax.plot(ee_t, ee_x, label="x (tool)", color="tab:blue", linewidth=1.2)
    if s_t.size:
        ax.plot(s_t, x_e, label="x_e (surface)", color="tab:brown", linestyle="--", linewidth=1.0)
    ref_t = _array(series, "reference_t")
    if ref_t.size:
        ax.plot(ref_t, _array(series, "reference_x"), label="x_r (reference)", color="tab:gray",
                linestyle=":", linewidth=1.0)
    if ee_t.size or s_t.size:
        ax.legend(loc="best")
    else:
        _no_data(ax, "tool or surface position")
    ax.set_xlabel("time t [s]")
    ax.set_ylabel("x [m]")
    ax.set_title(_title("Tool and surface position", scenario, strategy))
    ax.grid(True, alpha=0.3)
    return fig


def plot_impedance(series: Mapping[str, Any], scenario: str, strategy: str) -> Figure:
    """Damping d(t) and stiffness k(t) of the impedance model."""
    fig = _figure(rows=2, height=2.6)
    ax_d, ax_k = fig.subplots(2, 1, sharex=True)
    t = _array(series, "state_t")
    for ax, key, name, unit, color in ((ax_d, "d", "damping d", "N·s/m", "tab:green"),
                                       (ax_k, "k", "stiffness k", "N/m", "tab:purple")):
        values = _array(series, key)
        if t.size and values.size == t.size:
            ax.plot(t, values, label=f"{key}(t)", color=color, linewidth=1.2)
            ax.legend(loc="best")
        else:
            _no_data(ax, f"{name} (/impedance/state '{key}')")
        ax.set_ylabel(f"{name} [{unit}]")
        ax.grid(True, alpha=0.3)
    ax_k.set_xlabel("time t [s]")
    ax_d.set_title(_title("Impedance parameters", scenario, strategy))
    return fig


def run_figures(series: Mapping[str, Any], f_r: Union[float, np.ndarray], scenario: str, strategy: str,
                out_dir: PathLike) -> Dict[str, Path]:
    """All figures of one run into `out_dir`: force.png, position.png, impedance.png."""
    out = Path(out_dir)
    return {
        "force": save_png(plot_force(series, f_r, scenario, strategy), out / "force.png"),
        "position": save_png(plot_position(series, scenario, strategy), out / "position.png"),
        "impedance": save_png(plot_impedance(series, scenario, strategy), out / "impedance.png"),
    }


def plot_compare(runs: Sequence[Run], by: str = "scenario") -> Figure:
    """Force traces of several runs: one axis per scenario (``by="scenario"``, strategies
    overlaid) or per strategy (``by="strategy"``, scenarios overlaid), f_r dashed."""
    if by not in ("scenario", "strategy"):
        raise ValueError(f"by={by!r}: expected 'scenario' or 'strategy'")
    if not runs:
        raise ValueError("compare_figure needs at least one run")
    other = "strategy" if by == "scenario" else "scenario"
    groups: Dict[str, List[Run]] = {}
    for run in runs:
        groups.setdefault(getattr(run, by), []).append(run)
    fig = _figure(rows=len(groups), height=3.0)
    axes = np.atleast_1d(fig.subplots(len(groups), 1, squeeze=False)[:, 0])
    for ax, (name, members) in zip(axes, groups.items()):
        references = set()
        for run in members:
            t, f = contact_force(run.series)
            ax.plot(t, f, linewidth=1.1, label=run.label or f"f, {getattr(run, other)}")
            ref = _reference(t, run.f_r)
            key = (float(ref[0]) if ref.size and np.all(ref == ref[0]) else id(run))
            if t.size and key not in references:
                references.add(key)
                ax.plot(t, ref, color="black", linestyle="--", linewidth=0.9,
                        label="f_r" if len(references) == 1 else None)
        ax.set_title(f"Force tracking — {by} {name}")
        ax.set_xlabel("time t [s]")
        ax.set_ylabel("force [N]")
        ax.grid(True, alpha=0.3)
        ax.legend(loc="lower right")
    return fig


def compare_figure(runs: Sequence[Run], path: PathLike, by: str = "scenario") -> Path:
    """`plot_compare` written to `path` as PNG."""
    return save_png(plot_compare(runs, by), path)
