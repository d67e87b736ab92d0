"""Issue 18's acceptance, on the core backend: with a sensor bias on six axes and a tool of
0.5 kg (centre of mass 5 cm down the tool axis), the TRUE contact force (/contact/wrench)
tracks f_r within DESIGN §10's bounds and as closely as with an ideal sensor once the
controller zeroes and compensates; without zeroing and compensation it does not (the bias on
fx goes straight into the force: the controller tracks its own reading, which is off by it).
"""
from __future__ import annotations

import pytest

from vuf_bringup import scenario as scenarios
from vuf_bringup.runner import run_scenario

BIAS = [0.5, -0.3, 0.8, 0.02, -0.01, 0.03]
SENSOR = [f"sensor.bias={BIAS}", "sensor.tool_mass=0.5", "sensor.tool_com=[0.0, 0.0, 0.05]"]
COMPENSATED = ["ft.tool_mass=0.5", "ft.tool_com=[0.0, 0.0, 0.05]"]  # zeroing at start-up is the default
UNCOMPENSATED = ["ft.zero_on_start=false"]
DURATION = 10.0  # s: the plane and incline settle within 3 s of contact, the sine gets one surface period


def _run(name: str, overrides, tmp_path, tag: str) -> dict:
    sc = scenarios.load(name, overrides, strategy="vuf_mraic", duration=DURATION)
    metrics = run_scenario(sc, "core", tmp_path / tag, figures=False).metrics
    assert metrics["force_source"] == "/contact/wrench"
    return metrics


def _tracking(name: str, force: dict) -> float:
    """The DESIGN §10 measure of the surface: |steady-state error| (plane, incline) or rms (sine)."""
    return force["rms_error_N"] if name == "sine" else abs(force["steady_state_error_N"])


@pytest.mark.timeout(900)  # three 10 s core runs: ~1 min on a loaded machine
@pytest.mark.parametrize("name", ["plane", "incline", "sine"])
def test_true_force_tracks_with_a_real_sensor_only_when_zeroed_and_compensated(name, tmp_path):
    f_r = scenarios.load(name).task.f_r
    bound = 0.1 if name == "sine" else 0.05
    ideal = _run(name, [], tmp_path, "ideal")["force"]
    real = _run(name, SENSOR + COMPENSATED, tmp_path, "compensated")
    naive = _run(name, SENSOR + UNCOMPENSATED, tmp_path, "uncompensated")
    true, seen = real["force"], real["force_measured"]
    assert _tracking(name, ideal) <= bound, ideal
    # zeroed and compensated: the true force within the bounds, and as with the ideal sensor
    assert _tracking(name, true) <= bound, true
    assert abs(_tracking(name, true) - _tracking(name, ideal)) <= 0.01, (true, ideal)
    assert true["overshoot_N"] <= 0.1 * f_r and true["samples_out_of_contact"] == 0, true
    # what the controller read was the reading, bias and all: f_measured - f = bias on fx
    assert seen["steady_state_error_N"] == pytest.approx(true["steady_state_error_N"] - BIAS[0], abs=0.01)
    # not compensated: the controller tracks its biased reading, the true force misses by the bias
    assert _tracking(name, naive["force_measured"]) <= bound, naive["force_measured"]
    assert naive["force"]["steady_state_error_N"] == pytest.approx(BIAS[0], abs=0.1), naive["force"]
    assert _tracking(name, naive["force"]) > 4 * bound, naive["force"]
