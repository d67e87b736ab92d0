"""metrics.json's ``guard`` block (Sec. 3.3): the controller's violation count for monitor and
enforce alike, and the applied (d, k) re-checked from the recorded series."""
import json

import numpy as np
import pytest

from vuf_bringup import scenario as scenarios
from vuf_bringup.analysis.guard_metrics import applied_violations, guard_cell, guard_metrics
from vuf_bringup.runner import run_scenario
from vuf_controller.params import ControllerParams

DT = 0.002


def test_counter_restarts_are_summed_not_lost():
    # 3 violations, a restart after a fault (counter back to 0), then 2 more
    series = {"state_t": np.arange(8) * DT, "guard_violations": np.array([0, 1, 2, 3, 0, 1, 1, 2.0]),
              "d": np.full(8, 40.0), "k": np.zeros(8)}
    g = guard_metrics(series, ControllerParams(guard_mode="monitor"))
    assert g["violations"] == 5 and g["steps"] == 8 and g["mode"] == "monitor"


def test_applied_violations_are_the_steps_that_break_either_condition():
    t = np.arange(6) * DT
    m, psi = 2.0, 1.0
    d = np.array([40.0, 40.0, 40.5, 40.2, 1.5, 1.5])
    k = np.array([0.0, 0.0, 0.0, 0.0, 0.0, 10.0])
    # step 2: D rises with K = 0, breaks (2); step 3: a fall, fine; step 4: D = 1.5 < psi m = 2, (1);
    # step 5: (1) again, and K jumps by 10 with 2 psi K dt = 0.04 of budget, (2)
    assert applied_violations(t, d, k, m, psi, 40.0, 0.0) == 3


def test_fixed_strategies_report_the_guard_off():
    series = {"state_t": np.arange(3) * DT, "guard_violations": np.zeros(3), "d": np.full(3, 1.0), "k": np.zeros(3)}
    g = guard_metrics(series, ControllerParams(strategy="constant", d=1.0, m=2.0, guard_mode="enforce"))
    assert g["mode"] == "off" and g["violations"] == 0
    assert g["applied_violations"] == 3                      # d = 1 < psi m = 2: constant d breaks (1) too
    assert guard_cell({"guard": g}) == "off, applied 3" and guard_cell({}) == "n/a"


@pytest.mark.parametrize("mode", ["monitor", "enforce"])
def test_a_run_writes_the_guard_block(tmp_path, mode):
    sc = scenarios.load("incline", [f"controller.guard_mode={mode}"], strategy="vuf_mraic", duration=1.0)
    outcome = run_scenario(sc, "core", tmp_path / mode, figures=False)
    g = json.loads((tmp_path / mode / "metrics.json").read_text())["guard"]
    assert g == outcome.metrics["guard"]
    assert g["mode"] == mode and g["steps"] == sc.steps
    assert g["violations"] == int(outcome.series["guard_violations"][-1]) > 0   # the contact transient
    if mode == "monitor":
        assert g["applied_violations"] == g["violations"]   # applied unchanged: the same steps
    else:
        assert g["applied_violations"] == 0
    assert guard_cell({"guard": g}).startswith(f"{mode} {g['violations']}/{g['steps']}")
