"""MRAC (Eqs. 14-19) alone on a first-order plant with an unknown gain.

The truth is the reference model's exact solution (matrix exponential of its state equation for
piecewise-constant r, scipy), not our discretisation: the plant output must converge to it, and
the adaptive gain to 1 / b.
"""
from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.linalg import expm

from vuf_controller import mrac
from vuf_controller.params import ControllerParams

DT = 0.001


def exact_reference(r: np.ndarray, zeta: float, omega: float, dt: float) -> np.ndarray:
    """y_m(t) of y'' + 2 zeta w y' + w^2 y = w^2 r, zero initial state, r piecewise constant."""
    a = np.array([[0.0, 1.0, 0.0], [-omega ** 2, -2.0 * zeta * omega, omega ** 2], [0.0, 0.0, 0.0]])
    phi = expm(a * dt)
    state = np.zeros(3)
    out = np.empty(r.size)
    for i, ri in enumerate(r):
        state[2] = ri
        out[i] = state[0]
        state = phi @ state
    return out


@pytest.mark.parametrize("b", [0.3, 1.0, 4.0])
def test_plant_output_converges_to_reference_model(b):
    params = ControllerParams(mrac_gamma=2.0, mrac_omega_m=8.0)
    tau = 0.05
    r = np.concatenate([np.full(15000, 5.0), np.full(15000, 2.0), np.full(15000, 8.0)])
    y_m = exact_reference(r, params.mrac_zeta, params.mrac_omega_m, DT)
    state, y = mrac.MracState(), 0.0
    ys, gains = np.empty(r.size), np.empty(r.size)
    for i, ri in enumerate(r):
        u = state.k_a * ri                       # the control applied this period
        y_dot = (b * u - y) / tau
        state, out = mrac.step(state, mrac.MracInputs(y, y_dot, ri), params, DT)
        ys[i], gains[i] = y, out.k_a
        y += DT * (b * out.u - y) / tau
    for end in (14999, 29999, 44999):            # the end of each constant-r segment
        window = slice(end - 1000, end)
        assert np.max(np.abs(ys[window] - y_m[window])) <= 0.01 * r[end]
        assert gains[end] == pytest.approx(1.0 / b, rel=0.01)


def test_gate_relaxes_gain_toward_one_and_restarts_model_from_measurement():
    """Out of contact: no adaptation from the error, k_a - 1 decays as exp(-t / leak_tau), the
    reference model restarts from the measured force."""
    params = ControllerParams()
    state = mrac.MracState(y_m=3.0, y_m_dot=2.0, k_a=1.7)
    state, out = mrac.step(state, mrac.MracInputs(0.01, 4.0, 5.0, active=False), params, DT)
    decay = math.exp(-DT / params.mrac_leak_tau)
    assert state.k_a == pytest.approx(1.0 + 0.7 * decay, rel=1e-12)
    assert (state.y_m, state.y_m_dot, out.u) == (0.01, 0.0, state.k_a * 5.0)
    for _ in range(int(round(5 * params.mrac_leak_tau / DT)) - 1):
        state, out = mrac.step(state, mrac.MracInputs(0.0, 0.0, 5.0, active=False), params, DT)
    assert state.k_a == pytest.approx(1.0 + 0.7 * math.exp(-5.0), rel=1e-9)


def test_normalised_adaptation_is_alike_for_any_reference():
    """du/dt = -Gamma r^2 / (eps + r^2) * e_d: the same force-error response for f_r = 1 and 20."""
    params = ControllerParams(mrac_epsilon=1e-6)
    rates = []
    for r in (1.0, 20.0):
        state = mrac.MracState(y_m=r, y_m_dot=0.0, k_a=1.0)
        new, _ = mrac.step(state, mrac.MracInputs(r - 0.5, 0.0, r), params, DT)
        rates.append((new.k_a - 1.0) * r / DT)   # du/dt
    assert rates[0] == pytest.approx(rates[1], rel=1e-5)
    assert rates[0] == pytest.approx(params.mrac_gamma * 2.0 * 0.5, rel=1e-5)   # -Gamma * e_d, e_d = -1
