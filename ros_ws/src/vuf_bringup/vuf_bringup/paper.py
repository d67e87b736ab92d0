"""`vuf paper`: the paper's Section 5 (plane, incline, sine × constant, FTSMC, VUF-MRAIC),
run at the paper's settings, with figures in the layout of Figs 13–18 and report.md checking
each claim at DESIGN §10's tolerances. Runs go to a pool of worker processes (both cores).
"""
from __future__ import annotations

import json
import os
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Dict, List, Optional, Sequence, Tuple

from . import scenario as scenarios
from .analysis.guard_metrics import GUARD_COLUMN, guard_cell
from .analysis.ideal_contact import ideal_contact
from .runner import run_scenario

SERIES_KEYS = ("t", "force", "ee_t", "ee_x", "surface_t", "x_e", "state_t", "d", "k", "reference_t", "reference_x")


@dataclass(frozen=True)
class PaperRun:
    key: str  # e.g. "incline/constant_d350"
    scenario: str
    strategy: str
    overrides: Tuple[str, ...]
    label: str


def paper_runs() -> List[PaperRun]:
    """Section 5's runs: m = 2, k = 0, f_r = 5 N, k_e = 320 N/m, dt = 2 ms, 25 s (the shipped
    scenarios); d = 40, except constant on the incline (d = 350) and VUF-MRAIC on the sine
    (d = 40, k = 40); on the sine, constant impedance for each d the paper tries (40, 100, 350)."""
    runs = [PaperRun("plane/constant", "plane", "constant", ("controller.d=40", "controller.k=0"), "constant d=40")]
    for name in ("plane", "incline"):
        runs.append(PaperRun(f"{name}/ftsmc", name, "ftsmc", ("controller.d=40", "controller.k=0"), "FTSMC"))
        runs.append(PaperRun(f"{name}/vuf_mraic", name, "vuf_mraic", ("controller.d=40", "controller.k=0"), "VUF-MRAIC"))
    runs.append(PaperRun("incline/constant", "incline", "constant", ("controller.d=350", "controller.k=0"),
                         "constant d=350"))
    for d in (40, 100, 350):
        runs.append(PaperRun(f"sine/constant_d{d}", "sine", "constant", (f"controller.d={d}", "controller.k=0"),
                             f"constant d={d}"))
    runs.append(PaperRun("sine/ftsmc", "sine", "ftsmc", ("controller.d=40", "controller.k=0"), "FTSMC"))
    runs.append(PaperRun("sine/vuf_mraic", "sine", "vuf_mraic", ("controller.d=40", "controller.k=40"),
                         "VUF-MRAIC d0=40, k0=40"))
    return runs + ablation_runs()


#: the ablation of issue 13: each part of VUF-MRAIC switched off alone, same surfaces and gains
ABLATION: Tuple[Tuple[str, str, Tuple[str, ...], str], ...] = (
    ("mrac_only", "vuf_mraic", ("controller.g_d=0", "controller.g_k=0"), "MRAC only (delta_d = delta_k = 0)"),
    ("vuf_only", "vuf_mraic", ("controller.mrac_gamma=0",), "variable universe only (k_a = 1)"),
    ("table1", "vuf_mraic", ("controller.rule_base=table1",), "VUF-MRAIC, Table 1 as printed"),
)


def ablation_runs() -> List[PaperRun]:
    """MRAC only, variable universe only and Table 1's rule base on each surface, at the gains
    of that surface's VUF-MRAIC run (sine: d0 = 40, k0 = 40); plus constant d = 40 on the incline
    (the other surfaces have it already) and, on the sine, k adapted as the paper does."""
    runs = [PaperRun("incline/constant_d40", "incline", "constant", ("controller.d=40", "controller.k=0"),
                     "constant d=40")]
    for name in ("plane", "incline", "sine"):
        base = ("controller.d=40", "controller.k=40" if name == "sine" else "controller.k=0")
        for key, strategy, extra, label in ABLATION:
            runs.append(PaperRun(f"{name}/{key}", name, strategy, base + extra, label))
    # k adaptation is off by default (ControllerParams.g_k); only the sine has a k0 for it to move
    runs.append(PaperRun("sine/k_adapt", "sine", "vuf_mraic", ("controller.d=40", "controller.k=40", "controller.g_k=2"),
                         "VUF-MRAIC with k adapted (g_k = 2)"))
    return runs


#: the ablation table's columns: (label, key per surface)
ABLATION_COLUMNS: Tuple[Tuple[str, Dict[str, str]], ...] = (
    ("constant d = 40", {"plane": "plane/constant", "incline": "incline/constant_d40", "sine": "sine/constant_d40"}),
    ("MRAC only", {s: f"{s}/mrac_only" for s in ("plane", "incline", "sine")}),
    ("variable universe only", {s: f"{s}/vuf_only" for s in ("plane", "incline", "sine")}),
    ("VUF-MRAIC", {s: f"{s}/vuf_mraic" for s in ("plane", "incline", "sine")}),
    ("VUF-MRAIC, Table 1", {s: f"{s}/table1" for s in ("plane", "incline", "sine")}),
    ("VUF-MRAIC, k adapted (g_k = 2)", {"sine": "sine/k_adapt"}),
    ("FTSMC", {s: f"{s}/ftsmc" for s in ("plane", "incline", "sine")}),
)


def _run_one(run: PaperRun, out_dir: str, backend: str, duration: Optional[float]) -> Dict[str, Any]:
    sc = scenarios.load(run.scenario, run.overrides, strategy=run.strategy, duration=duration)
    outcome = run_scenario(sc, backend, Path(out_dir) / run.key.replace("/", "-"), overwrite=True)
    series = {k: outcome.series[k] for k in SERIES_KEYS if k in outcome.series}
    c, env = sc.controller, sc.environment
    approach = dict(m=c.m, d=c.d, k=c.k, k_e=env.k_e, f_r=sc.task.f_r, gap=sc.task.gap)
    return {"key": run.key, "metrics": outcome.metrics, "series": series, "f_r": sc.task.f_r, "approach": approach}


def run_all(out_dir: Path, backend: str = "core", workers: int = 0, duration: Optional[float] = None,
            progress: Callable[[str], None] = print) -> Dict[str, Dict[str, Any]]:
    runs = paper_runs()
    workers = workers or min(len(runs), os.cpu_count() or 1)
    results: Dict[str, Dict[str, Any]] = {}
    start = time.monotonic()
    progress(f"vuf paper: {len(runs)} runs on {workers} worker processes ({backend} backend)")
    from .precompile import ensure_compiled

    ensure_compiled(lambda text: progress(f"vuf paper: {text}"))  # once here, not in every worker at once
    with ProcessPoolExecutor(max_workers=workers) as pool:
        futures = {pool.submit(_run_one, r, str(out_dir), backend, duration): r for r in runs}
        for i, future in enumerate(as_completed(futures), 1):
            run = futures[future]
            result = future.result()
            results[run.key] = result
            f = result["metrics"]["force"]
            progress(f"[{i:2d}/{len(runs)}] {run.key:<22} ss error {_fmt(f['steady_state_error_N'])} N, "
                     f"rms {_fmt(f['rms_error_N'])} N  ({time.monotonic() - start:5.1f} s)")
    return results


def _fmt(v, spec="{:+.4f}") -> str:
    return "n/a" if v is None else spec.format(v)


@dataclass(frozen=True)
class Claim:
    text: str
    passed: bool
    numbers: str
    kind: str = ""   # whose claim and whose number: the paper's, calibrated (from what), or our tolerance


def check_claims(results: Dict[str, Dict[str, Any]]) -> List[Claim]:
    """Section 5's claims at DESIGN §10's tolerances; a claim whose metrics a run did not
    yield (a run shorter than contact + 2 s has no error metrics) fails and says so."""
    force = {key: r["metrics"]["force"] for key, r in results.items()}
    missing = sorted(key for key, f in force.items() if any(f.get(name) is None for name in _CLAIM_METRICS))
    if missing:
        return [Claim(text, False, "not measured: no error metrics for " + ", ".join(missing) + " (they start "
                      "2 s after contact: is the run too short?)", kind) for text, kind in zip(CLAIMS, KINDS)]
    claims = _check(force, results) + _check_issue13(force, results)
    return [Claim(c.text, c.passed, c.numbers, kind) for c, kind in zip(claims, KINDS)]


CLAIMS = ("5.1 plane, constant d = 40: no overshoot (≤ 2 % of f_r) and |ss error| ≤ 0.05 N",
          "5.2 incline, constant d = 350: settles at 6.8 ± 0.2 N (not at f_r)",
          "5.2 incline, VUF-MRAIC: reaches f_r, |ss error| ≤ 0.05 N",
          "5.2 incline, FTSMC (reconstruction): reaches f_r, |ss error| ≤ 0.1 N",
          "5.3 sine, VUF-MRAIC: RMS error ≤ 1/3 of the best constant impedance (d ∈ {40, 100, 350})",
          "5.3 sine, constant impedance: the error persists for every d (max |error| > 0.1 N)",
          "5.3 sine, FTSMC (reconstruction): tracks better than the best constant impedance",
          "smooth contact, VUF-MRAIC: from first touch to f_r no dip > 0.1 N below the running maximum, "
          "overshoot ≤ 5 % of f_r, on plane, incline and sine",
          "ablation: the variable universe improves on MRAC alone (rms error ≤ MRAC only's on every surface)")
KINDS = ("the paper's claim ('no oscillation'); the 2 % is our tolerance",
         "calibrated: DESIGN §4 chooses the incline's slope so that d = 350 settles at 6.8 N; this checks the "
         "calibration, not the method",
         "the paper's claim (tracks f_r on the incline); the 0.05 N is our tolerance",
         "our reconstruction of the paper's baseline; the 0.1 N is our tolerance",
         "our target (DESIGN §10); the paper claims better tracking than constant impedance, without a ratio",
         "the paper's claim",
         "the paper's claim about its baseline, on our reconstruction",
         "our target (issue 13); the paper describes the contact as smooth",
         "our measurement (issue 13): which part does the work")
_CLAIM_METRICS = ("overshoot_N", "steady_state_error_N", "rms_error_N", "max_abs_error_N")


def _check(force: Dict[str, Dict[str, Any]], results: Dict[str, Dict[str, Any]]) -> List[Claim]:
    f_r = results["plane/constant"]["f_r"]
    claims = []
    p = force["plane/constant"]
    ok = p["overshoot_N"] <= 0.02 * f_r and abs(p["steady_state_error_N"]) <= 0.05
    a = results["plane/constant"]["approach"]
    ideal = ideal_contact(**a)
    claims.append(Claim(CLAIMS[0], ok,
                        f"overshoot {p['overshoot_N']:.4f} N (limit {0.02 * f_r:.2f}), ss error "
                        f"{p['steady_state_error_N']:+.4f} N. The impedance law on a perfect arm (ideal "
                        f"tracking, exact solution) from the same start {a['gap'] * 1e3:g} mm short of the plane "
                        f"hits it at {ideal.entry_speed_m_s:.3f} m/s and overshoots by {ideal.overshoot_N:.4f} N "
                        f"({ideal.overshoot_N / f_r:.1%} of f_r): the approach, not the arm, "
                        f"{'already breaks' if ideal.overshoot_N > 0.02 * f_r else 'keeps within'} the limit"))
    c = force["incline/constant"]
    settled = f_r - c["steady_state_error_N"]
    claims.append(Claim(CLAIMS[1], abs(settled - 6.8) <= 0.2,
                        f"final force {settled:.3f} N"))
    v = force["incline/vuf_mraic"]
    claims.append(Claim(CLAIMS[2],
                        abs(v["steady_state_error_N"]) <= 0.05, f"ss error {v['steady_state_error_N']:+.4f} N"))
    fi = force["incline/ftsmc"]
    claims.append(Claim(CLAIMS[3],
                        abs(fi["steady_state_error_N"]) <= 0.1, f"ss error {fi['steady_state_error_N']:+.4f} N"))
    best_key = min((k for k in force if k.startswith("sine/constant")), key=lambda k: force[k]["rms_error_N"])
    best = force[best_key]["rms_error_N"]
    vs = force["sine/vuf_mraic"]["rms_error_N"]
    claims.append(Claim(CLAIMS[4],
                        vs <= best / 3.0, f"VUF-MRAIC rms {vs:.4f} N; best constant {best_key.split('_')[-1]} "
                        f"rms {best:.4f} N (ratio {vs / best:.3f})"))
    worst_const = min(force[k]["max_abs_error_N"] for k in force if k.startswith("sine/constant"))
    claims.append(Claim(CLAIMS[5],
                        worst_const > 0.1, f"smallest max |error| over d ∈ {{40, 100, 350}}: {worst_const:.4f} N"))
    fs = force["sine/ftsmc"]["rms_error_N"]
    claims.append(Claim(CLAIMS[6],
                        fs < best, f"FTSMC rms {fs:.4f} N vs best constant {best:.4f} N"))
    return claims


def _check_issue13(force: Dict[str, Dict[str, Any]], results: Dict[str, Dict[str, Any]]) -> List[Claim]:
    f_r = results["plane/constant"]["f_r"]
    claims = []
    parts, ok = [], True
    for name in ("plane", "incline", "sine"):
        f = force[f"{name}/vuf_mraic"]
        dip, over = f.get("contact_dip_N"), f["overshoot_N"]
        ok = ok and dip is not None and dip <= 0.1 and over <= 0.05 * f_r
        parts.append(f"{name} dip {_fmt(dip, '{:.3f}')} N, overshoot {over:.3f} N")
    claims.append(Claim(CLAIMS[7], ok, "; ".join(parts) + f" (limits 0.1 N, {0.05 * f_r:.2f} N)"))
    parts, ok = [], True
    for name in ("plane", "incline", "sine"):
        both, mrac = force[f"{name}/vuf_mraic"]["rms_error_N"], force[f"{name}/mrac_only"]["rms_error_N"]
        ok = ok and both <= mrac
        parts.append(f"{name} {both:.4f} vs {mrac:.4f} N")
    claims.append(Claim(CLAIMS[8], ok, "VUF-MRAIC vs MRAC only: " + "; ".join(parts)))
    return claims


def ablation_table(results: Dict[str, Dict[str, Any]]) -> str:
    """One row per variant, per surface: rms error (t >= contact + 2 s), overshoot, |ss error|,
    and the range of d(t) after contact."""
    surfaces = ("plane", "incline", "sine")
    head = "| variant | " + " | ".join(f"{s}: rms / overshoot / ss (N); d range" for s in surfaces) + " |"
    rows = [head, "|---|" + "---|" * len(surfaces)]
    for label, keys in ABLATION_COLUMNS:
        cells = []
        for s in surfaces:
            r = results.get(keys.get(s, ""))
            if r is None:
                cells.append("—")
                continue
            f = r["metrics"]["force"]
            d, t, t_c = r["series"].get("d"), r["series"].get("state_t"), r["metrics"].get("contact_time_s")
            if d is not None and t is not None and t_c is not None:
                d = [v for v, tv in zip(d, t) if tv >= t_c]
            span = f"{min(d):.0f}–{max(d):.0f}" if d is not None and len(d) else "n/a"
            cells.append(f"{_fmt(f['rms_error_N'], '{:.4f}')} / {_fmt(f['overshoot_N'], '{:.3f}')} / "
                         f"{_fmt(f['steady_state_error_N'])}; {span}")
        rows.append(f"| {label} | " + " | ".join(cells) + " |")
    return "\n".join(rows) + "\n"


def metrics_table(results: Dict[str, Dict[str, Any]]) -> str:
    rows = ["| run | settings | contact (s) | ss error (N) | rms error (N) | max abs error (N) | overshoot (N) | "
            f"settling (s) | {GUARD_COLUMN} |",
            "|---|---|---|---|---|---|---|---|---|"]
    labels = {r.key: r.label for r in paper_runs()}
    for key in [r.key for r in paper_runs()]:
        m = results[key]["metrics"]
        f = m["force"]
        rows.append(f"| {key} | {labels[key]} | {_fmt(m.get('contact_time_s'), '{:.3f}')} | "
                    f"{_fmt(f['steady_state_error_N'])} | {_fmt(f['rms_error_N'], '{:.4f}')} | "
                    f"{_fmt(f['max_abs_error_N'], '{:.4f}')} | {_fmt(f['overshoot_N'], '{:.4f}')} | "
                    f"{_fmt(f['settling_time_s'], '{:.2f}')} | {guard_cell(m)} |")
    return "\n".join(rows) + "\n"


def write_report(results: Dict[str, Dict[str, Any]], out_dir: Path, figures: Sequence[Path], backend: str) -> Path:
    claims = check_claims(results)
    passed = sum(c.passed for c in claims)
    lines = ["# Kong & Huang (2023), Section 5, reproduced", "",
             f"Backend: `{backend}`. Paper settings: m = 2, k = 0, f_r = 5 N, k_e = 320 N/m, x_e = 0.4 m, dt = 2 ms, "
             "25 s; d = 40 unless stated. FTSMC is our reconstruction of the paper's reference [15] "
             "(the paper does not print its law).", "",
             f"## Claims: {passed} of {len(claims)} pass", ""]
    lines += [f"- **{'PASS' if c.passed else 'FAIL'}** {c.text}: {c.numbers} *({c.kind})*" for c in claims]
    lines += ["", "## Ablation (issue 13): each part of VUF-MRAIC alone", "",
              "MRAC only: the fuzzy adaptation off (g_d = g_k = 0: d stays where the contact search and the "
              "stiffness floor put it). Variable universe only: Gamma = 0 (k_a = 1). Table 1: the paper's rule "
              "base as printed instead of the default `mirrored`. k adapted: g_k = 2, the paper's stiffness "
              "adaptation (off by default, g_k = 0; only the sine has a k0 for it to move). Contact search, the "
              "stiffness floor and the surface-rate damping are the same in every VUF-MRAIC variant.", "",
              ablation_table(results),
              "## Metrics (DESIGN §7; errors over t ≥ contact + 2 s, steady state = last 20 %)", "",
              metrics_table(results), "## Figures", ""]
    lines += [f"![{p.stem}]({p.name})" for p in figures]
    path = out_dir / "report.md"
    path.write_text("\n".join(lines) + "\n")
    ordered = [r.key for r in paper_runs() if r.key in results]  # the paper's order, not the order runs ended
    (out_dir / "metrics.json").write_text(json.dumps({k: results[k]["metrics"] for k in ordered}, indent=2) + "\n")
    return path
