"""The stability guard's block of metrics.json (Section 3.3; DESIGN §5) and its report cell.

    "guard": {"mode", "steps", "violations", "applied_violations", "psi"}

* ``mode``: the guard mode that ran: the scenario's ``guard_mode`` for ``vuf_mraic``, ``off`` for
  the strategies with fixed d, k (the guard never runs there).
* ``steps``: controller samples (/impedance/state messages).
* ``violations``: steps whose *proposed* (d, k) broke (1) D >= psi M or (2) K' + psi D' - 2 psi K
  <= 0: the controller's own count (``guard_violations`` in /impedance/state), summed over its
  restarts (the counter starts again at 0 when the strategy restarts after a fault).  In monitor
  mode these were applied, in enforce mode the guard changed them.
* ``applied_violations``: steps whose *applied* (d, k), as published, break (1) or (2), checked
  here from the d and k series (independently of the controller; the first step is judged
  against the scenario's d0, k0).  Enforce mode must give 0; monitor mode about ``violations``.
"""
from __future__ import annotations

from typing import Any, Dict, Mapping, Optional

import numpy as np

GUARD_COLUMN = "guard (Sec. 3.3)"
_TOL = 1e-9


def _count(counter: np.ndarray) -> int:
    """Total of a cumulative counter that may restart from 0."""
    if counter.size == 0:
        return 0
    c = np.nan_to_num(counter.astype(float), nan=0.0)
    steps = np.diff(c, prepend=0.0)
    restarted = steps < 0.0
    steps[restarted] = c[restarted]
    return int(round(float(np.sum(steps))))


def applied_violations(t: np.ndarray, d: np.ndarray, k: np.ndarray, m: float, psi: float,
                       d0: float, k0: float) -> int:
    """Steps of the applied (d, k) sequence that break (1) or (2) (per step, Δ/Δt on the samples)."""
    if t.size == 0:
        return 0
    d_prev = np.concatenate([[d0], d[:-1]])
    k_prev = np.concatenate([[k0], k[:-1]])
    dt = np.diff(t, prepend=t[0] - (t[1] - t[0] if t.size > 1 else 0.002))
    dt = np.where(dt > 0.0, dt, np.nan)
    lhs = (k - k_prev) + psi * (d - d_prev) - 2.0 * psi * k * dt
    scale = 1.0 + np.abs(k) + np.abs(k_prev) + psi * (np.abs(d) + np.abs(d_prev))
    broken = (d < psi * m - _TOL * (1.0 + psi * m)) | (lhs > _TOL * scale)
    return int(np.sum(broken & np.isfinite(lhs)))


def guard_metrics(series: Mapping[str, Any], controller: Any) -> Dict[str, Any]:
    """The ``guard`` block from a run's series (load_series) and its ControllerParams."""
    t = np.asarray(series.get("state_t", ()), dtype=float).ravel()
    mode = controller.guard_mode if controller.strategy == "vuf_mraic" else "off"
    out: Dict[str, Any] = {"mode": mode, "steps": int(t.size), "violations": 0, "applied_violations": None,
                           "psi": float(controller.guard_psi)}
    if t.size == 0:
        return out
    out["violations"] = _count(np.asarray(series.get("guard_violations", np.zeros(t.size)), dtype=float).ravel())
    d = np.asarray(series.get("d", ()), dtype=float).ravel()
    k = np.asarray(series.get("k", ()), dtype=float).ravel()
    if d.size == t.size and k.size == t.size:
        out["applied_violations"] = applied_violations(t, d, k, controller.m, controller.guard_psi,
                                                       controller.d, controller.k)
    return out


def guard_cell(metrics: Mapping[str, Any]) -> str:
    """One report.md table cell: e.g. "enforce 12407/12500, applied 0"; "n/a" when the metrics
    predate the guard block.  Column header: GUARD_COLUMN."""
    g: Optional[Mapping[str, Any]] = metrics.get("guard")
    if not g:
        return "n/a"
    applied = g.get("applied_violations")
    tail = "" if applied is None else f", applied {applied}"
    if g["mode"] == "off":
        return f"off{tail}"
    return f"{g['mode']} {g['violations']}/{g['steps']}{tail}"
