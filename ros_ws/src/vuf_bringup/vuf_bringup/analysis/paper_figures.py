"""Figures in the layout of the paper's Figs 13–18 from `vuf paper` results."""
from __future__ import annotations

from pathlib import Path
from typing import Any, Dict, List, Sequence, Tuple

import numpy as np

from .figures import _figure, save_png

Results = Dict[str, Dict[str, Any]]
COLOURS = ("tab:blue", "tab:orange", "tab:green", "tab:purple")


def _series(results: Results, key: str) -> Dict[str, np.ndarray]:
    return {k: np.asarray(v, dtype=float) for k, v in results[key]["series"].items()}


def _trajectory(ax, results: Results, key: str, title: str) -> None:
    s = _series(results, key)
    ax.plot(s["ee_t"], s["ee_x"], color="tab:blue", linewidth=1.2, label="x (tool)")
    ax.plot(s["surface_t"], s["x_e"], color="tab:brown", linestyle="--", linewidth=1.0, label="x_e (surface)")
    ax.set_title(title)
    ax.set_ylabel("x [m]")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="best", fontsize=8)


def _force(ax, results: Results, keys: Sequence[Tuple[str, str]], title: str) -> None:
    f_r = None
    for (key, label), colour in zip(keys, COLOURS):
        s = _series(results, key)
        ax.plot(s["t"], s["force"], color=colour, linewidth=1.1, label=f"f ({label})")
        f_r = results[key]["f_r"]
    ax.axhline(f_r, color="tab:red", linestyle="--", linewidth=1.0, label="f_r")
    ax.set_title(title)
    ax.set_ylabel("force [N]")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="best", fontsize=8)


def _three(results: Results, surface: str, constant: List[Tuple[str, str]], what: str, fig_no: int,
           out: Path) -> Path:
    fig = _figure(rows=3, height=2.5)
    axes = fig.subplots(3, 1, sharex=True)
    names = ((constant, "(a) constant impedance"), ([(f"{surface}/ftsmc", "FTSMC")], "(b) fuzzy terminal sliding mode"),
             ([(f"{surface}/vuf_mraic", "VUF-MRAIC")], "(c) VUF-MRAIC"))
    for ax, (keys, title) in zip(axes, names):
        if what == "force":
            _force(ax, results, keys, title)
        else:
            _trajectory(ax, results, keys[0][0], f"{title}: {keys[0][1]}")
    axes[-1].set_xlabel("time t [s]")
    fig.suptitle(f"Fig. {fig_no}: {'force' if what == 'force' else 'trajectory'} tracking, {surface}")
    return save_png(fig, out / f"fig{fig_no}_{surface}_{what}.png")


def paper_figures(results: Results, out: Path) -> List[Path]:
    out = Path(out)
    paths = []
    fig = _figure(rows=2, height=2.8)
    ax_x, ax_f = fig.subplots(2, 1, sharex=True)
    _trajectory(ax_x, results, "plane/constant", "(a) trajectory, constant d = 40")
    _force(ax_f, results, [("plane/constant", "constant d=40")], "(b) force, constant d = 40")
    ax_f.set_xlabel("time t [s]")
    fig.suptitle("Fig. 13: plane")
    paths.append(save_png(fig, out / "fig13_plane.png"))
    inc = [("incline/constant", "d=350")]
    paths.append(_three(results, "incline", inc, "trajectory", 14, out))
    paths.append(_three(results, "incline", inc, "force", 15, out))
    sine = [(f"sine/constant_d{d}", f"d={d}") for d in (40, 100, 350)]
    paths.append(_three(results, "sine", sine[:1], "trajectory", 16, out))
    paths.append(_three(results, "sine", sine, "force", 17, out))
    paths.append(_fig18(results, out))
    return paths


#: Fig. 18's variants (issue 13's ablation); those a result set lacks are left out
FIG18_VARIANTS = (("vuf_mraic", "VUF-MRAIC", "tab:green"), ("table1", "VUF-MRAIC, Table 1", "tab:olive"),
                  ("mrac_only", "MRAC only", "tab:blue"), ("vuf_only", "variable universe only", "tab:red"),
                  ("k_adapt", "VUF-MRAIC, k adapted (g_k = 2)", "tab:purple"))


def _fig18(results: Results, out: Path) -> Path:
    """d(t) and k(t) on the sine (the paper's Fig. 18), and d(t) on plane and incline, for
    VUF-MRAIC and each ablation variant."""
    fig = _figure(rows=4, height=2.3)
    axes = fig.subplots(4, 1, sharex=True)
    panels = (("sine", "d", "(a) damping d(t), sine"), ("sine", "k", "(b) stiffness k(t), sine"),
              ("plane", "d", "(c) damping d(t), plane"), ("incline", "d", "(d) damping d(t), incline"))
    for ax, (surface, what, title) in zip(axes, panels):
        for key, label, colour in FIG18_VARIANTS:
            if f"{surface}/{key}" not in results:
                continue
            s = _series(results, f"{surface}/{key}")
            ax.plot(s["state_t"], s[what], color=colour, linewidth=1.0, label=label)
        ax.set_ylabel("d [N·s/m]" if what == "d" else "k [N/m]")
        if what == "d":
            ax.set_yscale("log")
        ax.set_title(title)
        ax.grid(True, alpha=0.3)
    axes[0].legend(loc="upper right", fontsize=7, ncol=2)
    axes[-1].set_xlabel("time t [s]")
    fig.suptitle("Fig. 18: impedance parameters, VUF-MRAIC and its ablation")
    return save_png(fig, out / "fig18_sine_impedance.png")
