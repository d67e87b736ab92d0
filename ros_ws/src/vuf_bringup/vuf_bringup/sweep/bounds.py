"""DESIGN §10's force-tracking bounds, counted over a sweep: which runs meet every one.

Per run (issue 13's acceptance, DESIGN §10): no sample out of contact after the first contact,
no protective stop, overshoot <= 10 % of f_r, and |steady-state error| <= 0.05 N on a surface
that rests or moves steadily, rms error <= 0.1 N after contact + 2 s on the sine (whose
steady state is a tracking error, not a constant). A run that failed or never touched misses
them all. `vuf map` writes the table as maps/bounds.md, split at `split_k_e` (DESIGN: bounds
required up to 10,000 N/m, reported above).
"""
from __future__ import annotations

from typing import Any, Dict, List, Optional, Sequence, Tuple

SS_LIMIT_N = 0.05
RMS_LIMIT_N = 0.1
OVERSHOOT_FRACTION = 0.10
SPLIT_K_E = 10_000.0
K_E_KEY = "environment.k_e"


def misses(record: Dict[str, Any]) -> List[str]:
    """The bounds one sweep record misses, each with its number ([] = meets every bound)."""
    if record.get("status") != "ok" or not record.get("metrics"):
        return [f"run {record.get('status') or 'not run'}: {record.get('error') or ''}".strip()]
    m = record["metrics"]
    f = m.get("force") or {}
    if not f or m.get("contact_time_s") is None:
        return ["never touched the surface"]
    f_r = float(m["f_r_N"])
    out = []
    if f.get("samples_out_of_contact"):
        out.append(f"out of contact {f['samples_out_of_contact']}")
    if m.get("protective_stops"):
        out.append(f"protective stops {m['protective_stops']}")
    if m.get("surface") == "sine":
        rms = f.get("rms_error_N")
        if rms is None or rms > RMS_LIMIT_N:
            out.append(f"rms {'n/a' if rms is None else f'{rms:.3f}'} N")
    elif abs(f["steady_state_error_N"]) > SS_LIMIT_N:
        out.append(f"ss error {f['steady_state_error_N']:+.3f} N")  # no '|': it would split a table cell
    if f["overshoot_N"] > OVERSHOOT_FRACTION * f_r:
        out.append(f"overshoot {100.0 * f['overshoot_N'] / f_r:.0f} %")
    return out


def _label(record: Dict[str, Any]) -> str:
    grid = record.get("grid") or {}
    parts = [f"{v:g}" if isinstance(v, float) else str(v) for k, v in grid.items()
             if k not in ("scenario", "controller.strategy")]
    return "/".join(parts) or record.get("run", "?")


def bounds_table(records: Sequence[Dict[str, Any]], split_k_e: Optional[float] = SPLIT_K_E) -> str:
    """Markdown: per strategy, scenario and k_e range, runs meeting every bound and the others."""
    groups: Dict[Tuple[str, str, str], List[Dict[str, Any]]] = {}
    for r in records:
        strategy = (r.get("metrics") or {}).get("strategy") or (r.get("grid") or {}).get("controller.strategy", "?")
        k_e = (r.get("grid") or {}).get(K_E_KEY)
        span = "all"
        if split_k_e is not None and isinstance(k_e, (int, float)):
            span = f"≤ {split_k_e:,.0f}" if k_e <= split_k_e * (1 + 1e-9) else f"> {split_k_e:,.0f}"
        groups.setdefault((str(strategy), str(r.get("scenario")), span), []).append(r)
    lines = ["| strategy | scenario | k_e (N/m) | runs | meeting every bound | the others (grid values: misses) |",
             "|---|---|---|---|---|---|"]
    for (strategy, scenario, span), rs in sorted(groups.items()):
        bad = [(r, misses(r)) for r in rs]
        others = "; ".join(f"{_label(r)}: {', '.join(m)}" for r, m in bad if m) or "—"
        lines.append(f"| {strategy} | {scenario} | {span} | {len(rs)} | {sum(not m for _, m in bad)} | {others} |")
    return "\n".join(lines) + "\n"
