"""VUF-MRAIC on the simulated arm (core backend's stages, no bag), default gains, surfaces the
paper did not show: the failures issue 13 measured, a surface that steps away, a stiffness
step and a step in f_r mid-run. Pass criteria are DESIGN §10's."""
from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "support"))
from arm_loop import after_first_contact, run  # noqa: E402


def _tail_error(trace, seconds=1.0):
    t = trace["t"]
    last = t >= t[-1] - seconds
    return float(np.mean(trace["f_r"][last] - trace["f"][last]))


@pytest.mark.parametrize("name,k_e", [("plane", 2500.0), ("sine", 800.0), ("plane", 10000.0)])
def test_stiff_surfaces_keep_contact_and_track(name, k_e):
    """Issue 13: plane at 2500 N/m lost contact for good (ss error 5 N), sine at 800 N/m lost
    it for 3,000 samples."""
    trace = run(name, [f"environment.k_e={k_e}"], strategy="vuf_mraic", duration=8.0)
    c = after_first_contact(trace)
    assert np.all(trace["f"][c:] > 0.0)
    assert trace["f"].max() <= 1.1 * 5.0
    if name == "plane":
        assert abs(_tail_error(trace)) <= 0.05


@pytest.mark.parametrize("k_e,f_r", [(10000.0, 1.0), (100.0, 20.0)])
def test_sine_tracks_at_both_ends_of_the_range(k_e, f_r):
    """The 10,000 N/m sine at 1 N lost contact for 554 samples with 15 N peaks while the surface
    -rate estimate lagged the surface and k ran to k_max (the map of issue 13); the 100 N/m sine
    at 20 N settled too slowly (rms 0.18 N). At 1 N the stiff sine then overshot (24 % at
    9,587 N/m in the map): the joint integral's spring-back after the touch (pid.py) and a biased
    surface fit that let the damping floor fall (surface_id). DESIGN §10: no loss of contact, rms <= 0.1 N after
    contact + 2 s, overshoot <= 10 % of f_r."""
    trace = run("sine", [f"environment.k_e={k_e}", f"task.f_r={f_r}"], strategy="vuf_mraic", duration=25.0)
    c = after_first_contact(trace)
    assert np.all(trace["f"][c:] > 0.0)
    assert trace["f"].max() <= 1.1 * f_r
    t, e = trace["t"], trace["f_r"] - trace["f"]
    window = t >= t[c] + 2.0
    assert float(np.sqrt(np.mean(e[window] ** 2))) <= 0.1


def test_surface_that_steps_away_is_found_again():
    trace = run("plane", ["environment.surface=step", "environment.step_time=3.0", "environment.step_size=0.003",
                          "environment.k_e=2500.0"], strategy="vuf_mraic", duration=7.0)
    t, f = trace["t"], trace["f"]
    assert f[(t > 2.0) & (t < 3.0)].min() > 4.5              # pressing before the jump
    assert np.any(f[(t > 3.0) & (t < 3.1)] == 0.0)           # contact lost by the jump
    assert abs(_tail_error(trace)) <= 0.05                  # found and pressed again
    assert np.all(trace["k_a"] > 0.0)


@pytest.mark.parametrize("k_e,k_e_after", [(320.0, 800.0), (2000.0, 320.0)])
def test_stiffness_step_keeps_contact(k_e, k_e_after):
    """The stiffness changes under the pressing tool: the force jumps (or falls) by k_e_after /
    k_e at once (below f_max, and at 3,750 N/s below f_rate_max), and the controller brings it back
    to f_r without losing contact. The
    last approach is MRAC's: e_d = e' + 2 e -> 0 (Eq. 18) closes the error as exp(-2 t), so
    from 12.5 N it takes ~3 s to come within 0.05 N."""
    trace = run("plane", ["environment.surface=stiffness_step", "environment.step_time=3.0",
                          f"environment.k_e={k_e}", f"environment.k_e_after={k_e_after}"],
                strategy="vuf_mraic", duration=9.0)
    c = after_first_contact(trace)
    assert np.all(trace["f"][c:] > 0.0)
    assert not trace["fault"].any()
    assert abs(_tail_error(trace)) <= 0.05


@pytest.mark.parametrize("new_f_r", [10.0, 2.0])
def test_step_in_f_r_mid_run(new_f_r):
    trace = run("incline", ["environment.k_e=1000.0"], strategy="vuf_mraic", duration=7.0, f_r_step=(3.0, new_f_r))
    c = after_first_contact(trace)
    assert np.all(trace["f"][c:] > 0.0)
    assert abs(_tail_error(trace)) <= 0.05
    t = trace["t"]
    assert trace["f"][t > 3.0].max() <= 1.1 * max(new_f_r, 5.0)


def test_the_variable_universe_moves_d_where_the_rules_say():
    """During the first contact with a soft surface the force rises slowly with a large error:
    the rules lower d (faster loop) far below the contact-search damping; it is the fuzzy part
    doing that (g_d = 0 leaves d where the search put it)."""
    on = run("plane", ["environment.k_e=320.0"], strategy="vuf_mraic", duration=3.0)
    off = run("plane", ["environment.k_e=320.0", "controller.g_d=0.0"], strategy="vuf_mraic", duration=3.0)
    c = after_first_contact(on)
    assert on["d"][c:].min() < 0.6 * on["d"][c - 1]
    c_off = after_first_contact(off)
    assert off["d"][c_off:].min() >= off["d"][c_off - 1]   # only the floors can move d then, upward
