"""compute_metrics against hand-built force traces whose metrics are known in closed form."""
from __future__ import annotations

import json
import math

import numpy as np
import pytest

from vuf_bringup.analysis.metrics import MetricsParams, compute_metrics

DT = 0.002


def grid(t_end, dt=DT):
    return np.arange(int(round(t_end / dt)) + 1) * dt


def test_first_order_step_closed_form():
    f_r, tau, t_c, t_end = 10.0, 0.3, 1.0005, 10.0  # contact between samples: no sample sits on t_c
    t = grid(t_end)
    f = np.where(t > t_c, f_r * (1.0 - np.exp(-(t - t_c) / tau)), 0.0)
    out = compute_metrics({"t": t, "force": f}, f_r)
    k_contact = int(math.floor(t_c / DT)) + 1
    assert out["contact_time_s"] == pytest.approx(k_contact * DT, abs=1e-12)
    force = out["force"]
    assert force["overshoot_N"] == 0.0
    # Settling: f_r e^{-s/tau} <= max(0.02 f_r, 0.1) = 0.2  <=>  s >= tau ln 50.
    k_settle = math.ceil((t_c + tau * math.log(50.0)) / DT)
    assert force["settling_time_s"] == pytest.approx(k_settle * DT - k_contact * DT, abs=1e-9)
    # Errors over t >= contact + 2 s: a geometric series of e_k = f_r r^(k - k0) e^{-(t_k0 - t_c)/tau}.
    r = math.exp(-DT / tau)
    k0 = math.ceil(round((k_contact * DT + 2.0) / DT, 9))
    n = len(t) - k0
    e0 = f_r * math.exp(-(k0 * DT - t_c) / tau)
    assert force["max_abs_error_N"] == pytest.approx(e0, rel=1e-9)
    assert force["rms_error_N"] == pytest.approx(e0 * math.sqrt((1 - r ** (2 * n)) / (n * (1 - r * r))), rel=1e-9)
    # Steady state: the last 20 % of 0..10 s is t >= 8 s (sample 4000 on).
    ka = 4000
    m = len(t) - ka
    ea = f_r * math.exp(-(ka * DT - t_c) / tau)
    assert force["steady_state_error_N"] == pytest.approx(ea * (1 - r ** m) / (m * (1 - r)), rel=1e-9)


def test_underdamped_overshoot_is_the_second_order_peak():
    f_r, zeta, omega = 5.0, 0.3, 12.0
    omega_d = omega * math.sqrt(1 - zeta * zeta)
    t_peak = math.pi / omega_d
    dt = t_peak / 200  # a sample exactly on the peak
    t = np.arange(0, 4000) * dt
    phase = np.exp(-zeta * omega * t) * (np.cos(omega_d * t) + zeta / math.sqrt(1 - zeta ** 2) * np.sin(omega_d * t))
    f = f_r * (1 - phase) + 1e-9  # f > 0 from the first sample: contact at t = 0
    out = compute_metrics({"t": t, "force": f}, f_r)
    assert out["contact_time_s"] == 0.0
    assert out["force"]["overshoot_N"] == pytest.approx(f_r * math.exp(-math.pi * zeta / math.sqrt(1 - zeta ** 2)),
                                                        rel=1e-9)


@pytest.mark.parametrize("f_r, band", [(2.0, 0.1), (5.0, 0.1), (20.0, 0.4)])
def test_settling_band_is_max_of_relative_and_absolute(f_r, band):
    # Error falls linearly from E0 at contact to 0 at contact + L: it enters the band at
    # s = L (1 - band / E0) after contact.
    e0, length, t_c = 1.0, 4.0, 0.5
    t = grid(12.0, 0.001) + 0.0004  # no sample on a band crossing
    s = t - t_c
    f = np.where(t < t_c, 0.0, f_r - e0 * np.clip(1 - s / length, 0, None))
    out = compute_metrics({"t": t, "force": f}, f_r)
    first = t[t >= t_c][0]
    assert out["contact_time_s"] == pytest.approx(first)
    enter = t[np.flatnonzero(t - t_c >= length * (1 - band / e0))[0]]
    assert out["force"]["settling_time_s"] == pytest.approx(enter - first, abs=1e-12)


def test_sinusoid_about_f_r():
    f_r, amp, period = 6.0, 0.8, 0.5
    per = 100  # samples per period, a multiple of 4: the peaks are sampled
    t = np.arange(0, 40 * per) * (period / per)
    f = f_r + amp * np.sin(2 * np.pi * t / period)
    out = compute_metrics({"t": t, "force": f}, f_r)
    force = out["force"]
    assert out["contact_time_s"] == 0.0
    assert force["overshoot_N"] == pytest.approx(amp, rel=1e-12)
    assert force["max_abs_error_N"] == pytest.approx(amp, rel=1e-12)
    # Window t >= 2 s = 4 periods to the end: 36 whole periods less the last sample.
    window = t >= 2.0
    exact = np.sqrt(np.mean((amp * np.sin(2 * np.pi * t[window] / period)) ** 2))
    assert force["rms_error_N"] == pytest.approx(exact, rel=1e-12)
    assert force["rms_error_N"] == pytest.approx(amp / math.sqrt(2), rel=2e-3)
    # It oscillates beyond the 0.12 N band to the end: the last sample is inside the band, so
    # it "settles" only after the last excursion: within one period of the end.
    assert t[-1] - out["contact_time_s"] - force["settling_time_s"] < period


def test_steady_state_error_uses_the_last_fifth():
    t = grid(10.0)
    f = np.where(t >= 8.0 - 1e-12, 4.7, 9.0)  # anything before 8 s
    out = compute_metrics({"t": t, "force": f}, 5.0)
    assert out["force"]["steady_state_error_N"] == pytest.approx(0.3, abs=1e-12)
    assert out["force"]["final_force_N"] == pytest.approx(4.7, abs=1e-12)


def test_error_window_starts_two_seconds_after_contact():
    t = grid(10.0)
    contact = 1.0
    f = np.where(t < contact, 0.0, np.where(t < contact + 2.0, 50.0, 5.0 + np.where(np.arange(t.size) % 2, 0.3, -0.3)))
    out = compute_metrics({"t": t, "force": f}, 5.0)
    assert out["contact_time_s"] == pytest.approx(contact)
    assert out["force"]["rms_error_N"] == pytest.approx(0.3, rel=1e-12)
    assert out["force"]["max_abs_error_N"] == pytest.approx(0.3, rel=1e-12)
    assert out["force"]["overshoot_N"] == pytest.approx(45.0)
    assert out["force"]["settling_time_s"] is None  # |0.3| > max(0.1, 0.1) up to the last sample


def test_no_contact_gives_nulls_not_nans():
    t = grid(3.0)
    out = compute_metrics({"t": t, "force": np.zeros_like(t)}, 5.0)
    assert out["contact_time_s"] is None
    force = out["force"]
    assert force["rms_error_N"] is None and force["max_abs_error_N"] is None and force["settling_time_s"] is None
    assert force["overshoot_N"] == 0.0 and force["steady_state_error_N"] == 5.0
    assert "NaN" not in json.dumps(out)


def test_time_varying_f_r():
    t = grid(10.0)
    f_r = np.where(t < 5.0, 5.0, 8.0)
    f = f_r - 0.05
    out = compute_metrics({"t": t, "force": f}, f_r)
    assert out["force"]["settling_time_s"] == 0.0
    assert out["force"]["steady_state_error_N"] == pytest.approx(0.05)
    assert out["force"]["overshoot_N"] == 0.0


def test_keys_are_the_design_contract():
    t = grid(5.0)
    out = compute_metrics({"t": t, "force": np.full_like(t, 5.0)}, 5.0)
    assert {"contact_time_s", "force"} <= set(out)
    assert {"rms_error_N", "max_abs_error_N", "steady_state_error_N", "overshoot_N",
            "settling_time_s"} <= set(out["force"])
    json.dumps(out)  # plain JSON types


def test_bad_inputs_are_named():
    t = grid(1.0)
    with pytest.raises(ValueError, match="'t' has 501 samples but 'force' has 3"):
        compute_metrics({"t": t, "force": [1.0, 2.0, 3.0]}, 5.0)
    with pytest.raises(ValueError, match="force holds 1 non-finite"):
        compute_metrics({"t": t, "force": np.where(t == t[3], np.nan, 1.0)}, 5.0)
    with pytest.raises(ValueError, match="not sorted"):
        compute_metrics({"t": t[::-1], "force": np.ones_like(t)}, 5.0)
    with pytest.raises(KeyError, match="needs 't' and 'force'"):
        compute_metrics({"time": t}, 5.0)
    with pytest.raises(ValueError, match="f_r has 2 samples"):
        compute_metrics({"t": t, "force": np.ones_like(t)}, np.array([1.0, 2.0]))
    with pytest.raises(ValueError, match=r"steady_state_fraction=0.0: expected a number in"):
        MetricsParams(steady_state_fraction=0.0)
