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
    s = _series(results, "sine/vuf_mraic")
    fig = _figure(rows=2, height=2.6)
    ax_d, ax_k = fig.subplots(2, 1, sharex=True)
    ax_d.plot(s["state_t"], s["d"], color="tab:green", linewidth=1.1)
    ax_d.set_ylabel("damping d [N·s/m]")
    ax_d.set_title("(a) adaptive damping d(t)")
    ax_k.plot(s["state_t"], s["k"], color="tab:purple", linewidth=1.1)
    ax_k.set_ylabel("stiffness k [N/m]")
    ax_k.set_title("(b) adaptive stiffness k(t)")
    ax_k.set_xlabel("time t [s]")
    for ax in (ax_d, ax_k):
        ax.grid(True, alpha=0.3)
    fig.suptitle("Fig. 18: VUF-MRAIC impedance parameters on the sine surface")
    paths.append(save_png(fig, out / "fig18_sine_impedance.png"))
    return paths
