"""`vuf paper` end to end on short runs: every Section 5 run, the six figures, report.md with one
PASS/FAIL line per claim and the metrics table, metrics.json; the plane claim carries the
perfect-arm bound that explains it (tests/vuf_bringup/test_ideal_contact.py checks that bound)."""
import json
import re
import subprocess
import sys
from pathlib import Path

import pytest

from vuf_bringup.analysis.ideal_contact import ideal_contact
from vuf_bringup.paper import paper_runs

VUF = str(Path(sys.executable).with_name("vuf"))


@pytest.mark.timeout(1800)  # eleven runs: ~1 min quiet, far more on a loaded machine
def test_paper_writes_the_report_figures_and_metrics(tmp_path):
    out = tmp_path / "paper"
    proc = subprocess.run([VUF, "paper", "--out", str(out), "--duration", "4"], capture_output=True, text=True,
                          timeout=1800)  # a bound for a loaded machine, not a timing
    # 4 s: the contact search reaches the receding sine at 1.3 s, and errors start 2 s after contact
    assert proc.returncode in (0, 1), proc.stderr[-2000:]  # 1: claims fail on runs this short
    keys = [r.key for r in paper_runs()]
    n = len(keys)
    assert n == 22  # Section 5's 11 runs, issue 13's ablation and k adapted on the sine
    assert len(re.findall(rf"^\[\s*\d+/{n}\] ", proc.stdout, re.M)) == n, proc.stdout  # progress
    report = (out / "report.md").read_text()
    claims = re.findall(r"^- \*\*(PASS|FAIL)\*\* (.+)$", report, re.M)
    assert len(claims) == 9, report
    kinds = re.findall(r"^- \*\*(?:PASS|FAIL)\*\* .+ \*\((.+)\)\*$", report, re.M)
    assert len(kinds) == 9 and any(k.startswith("calibrated") for k in kinds), kinds  # each claim says whose it is
    assert "## Ablation" in report and "| MRAC only |" in report and "| variable universe only |" in report
    assert sum(v == "PASS" for v, _ in claims) == proc.stdout.count("PASS  ")
    for key in keys:
        assert f"| {key} |" in report
    figures = sorted(p.name for p in out.glob("fig1*.png"))
    assert figures == ["fig13_plane.png", "fig14_incline_trajectory.png", "fig15_incline_force.png",
                       "fig16_sine_trajectory.png", "fig17_sine_force.png", "fig18_sine_impedance.png"]
    assert all(f"]({name})" in report for name in figures)
    metrics = json.loads((out / "metrics.json").read_text())
    assert sorted(metrics) == sorted(keys)
    plane = next(text for _v, text in claims if text.startswith("5.1 plane"))
    bound = ideal_contact(m=2.0, d=40.0, k=0.0, k_e=320.0, f_r=5.0, gap=0.005)
    assert f"overshoots by {bound.overshoot_N:.4f} N" in plane and f"{bound.entry_speed_m_s:.3f} m/s" in plane, plane


def test_claims_without_metrics_fail_and_say_why():
    from vuf_bringup.paper import CLAIMS, check_claims

    short = {"overshoot_N": 0.0, "steady_state_error_N": None, "rms_error_N": None, "max_abs_error_N": None}
    results = {r.key: {"metrics": {"force": dict(short)}, "f_r": 5.0} for r in paper_runs()}
    claims = check_claims(results)
    assert [c.text for c in claims] == list(CLAIMS) and not any(c.passed for c in claims)
    assert all("too short" in c.numbers and "plane/constant" in c.numbers for c in claims)


def test_ablation_table_gives_the_range_of_d_after_contact():
    """Before contact d is d0 (held while the sensor is zeroed) and then the contact search's;
    the table is about what the adaptation does in contact."""
    from vuf_bringup.paper import ablation_table

    force = {"rms_error_N": 0.01, "overshoot_N": 0.0, "steady_state_error_N": 0.0}
    run = {"metrics": {"force": force, "contact_time_s": 0.5},
           "series": {"state_t": [0.0, 0.1, 0.4, 0.5, 1.0], "d": [40.0, 500.0, 500.0, 120.0, 60.0]}}
    table = ablation_table({"plane/vuf_mraic": run})
    assert "| VUF-MRAIC | 0.0100 / 0.000 / +0.0000; 60–120 | — | — |" in table
