"""Stability guard (Section 3.3): D >= psi m and K' + psi D' - 2 psi K <= 0.

The conditions are re-checked here from the applied (d, k) sequence, independently of guard.py.
"""
from __future__ import annotations

import numpy as np
import pytest

from vuf_controller import guard
from vuf_controller.params import ControllerParams
from vuf_controller.strategies import ControllerInputs, initial_state, step

DT = 0.002


def _random_forces(seed: int, n: int) -> np.ndarray:
    """A random walk with jumps and contact losses: keeps FC2 busy in every direction."""
    rng = np.random.default_rng(seed)
    f = 5.0 + np.cumsum(rng.normal(0.0, 0.15, n))
    jumps = rng.uniform(size=n) < 0.01
    f[jumps] += rng.normal(0.0, 4.0, jumps.sum())
    return np.clip(f, 0.0, 25.0)


def _drive(params: ControllerParams, forces: np.ndarray):
    state, d, k, flags, counts = initial_state(params), [], [], [], []
    for f in forces:
        state, out = step(state, ControllerInputs(float(f)), params, DT)
        d.append(out.d)
        k.append(out.k)
        flags.append(out.guard_active)
        counts.append(out.guard_violations)
    return np.array(d), np.array(k), np.array(flags), np.array(counts)


def _conditions(params, d, k):
    d_prev = np.concatenate([[params.d], d[:-1]])
    k_prev = np.concatenate([[params.k], k[:-1]])
    psi = params.guard_psi
    rate = (k - k_prev) / DT + psi * (d - d_prev) / DT - 2.0 * psi * k
    return d - psi * params.m, rate


@pytest.mark.parametrize("seed,k0,psi", [(1, 0.0, 1.0), (2, 30.0, 2.0), (3, 5.0, 10.0)])
def test_enforce_holds_both_conditions_every_step(seed, k0, psi):
    params = ControllerParams(guard_mode="enforce", k=k0, guard_psi=psi, mode="integrate", g_d=50.0, g_k=50.0)
    d, k, flags, counts = _drive(params, _random_forces(seed, 6000))
    margin, rate = _conditions(params, d, k)
    scale = 1.0 + np.abs(k) + psi * np.abs(d)
    assert np.all(margin >= -1e-9)
    assert np.all(rate * DT <= 1e-9 * scale)
    assert flags.sum() > 100 and counts[-1] == flags.sum()   # it had work to do


def test_monitor_counts_exactly_the_violating_steps():
    forces = _random_forces(4, 6000)
    monitored = ControllerParams(guard_mode="monitor", guard_psi=1.0)
    d, k, flags, counts = _drive(monitored, forces)
    d_off, k_off, _, _ = _drive(ControllerParams(guard_mode="off"), forces)
    assert np.array_equal(d, d_off) and np.array_equal(k, k_off)   # monitor changes nothing
    margin, rate = _conditions(monitored, d, k)
    scale = 1.0 + np.abs(k) + np.abs(d)
    violating = (margin < -1e-9) | (rate * DT > 1e-9 * scale)
    assert violating.sum() > 100
    assert np.array_equal(flags, violating)
    assert counts[-1] == violating.sum() and np.all(np.diff(counts) == violating[1:])


def test_monitor_flags_a_damping_below_psi_m():
    params = ControllerParams(guard_mode="monitor", d=3.0, d_min=1.0, m=2.0, guard_psi=2.0, strategy="vuf_mraic")
    _, _, flags, counts = _drive(params, np.full(200, 5.0))
    assert flags.all() and counts[-1] == 200


def test_projection_is_feasible_and_leaves_feasible_proposals_alone():
    rng = np.random.default_rng(9)
    m, psi, dt = 2.0, 1.5, DT
    for _ in range(2000):
        d0, k0 = rng.uniform(psi * m, 100.0), rng.uniform(0.0, 50.0)
        d1, k1 = d0 + rng.normal(0.0, 5.0), max(0.0, k0 + rng.normal(0.0, 5.0))
        d, k = guard.project(d0, k0, d1, k1, m, psi, dt, 1.0, 5000.0, 5000.0)
        assert guard.satisfied(d0, k0, d, k, m, psi, dt) and k >= 0.0
        if guard.satisfied(d0, k0, d1, k1, m, psi, dt):
            assert guard.guard_update(d0, k0, d1, k1, "enforce", m, psi, dt, 1.0, 5000.0, 5000.0)[:2] == (d1, k1)


# --- enforce keeps adapting (issue 13): the conditions re-derived here, not guard.satisfied ----

from hypothesis import given, settings, strategies as st  # noqa: E402

D_MIN, D_MAX, K_MAX = 1.0, 5000.0, 5000.0


def _holds(d0, k0, d, k, m, psi, dt):
    """(1) D >= psi M and (2) (K - K0)/dt + psi (D - D0)/dt - 2 psi K <= 0, with rounding slack."""
    slack = 1e-9 * (1.0 + abs(k) + abs(k0) + psi * (abs(d) + abs(d0)))
    return d >= psi * m - 1e-9 * (1.0 + psi * m) and (k - k0) + psi * (d - d0) - 2.0 * psi * k * dt <= slack


def _between(x, a, b, tol=1e-9):
    return min(a, b) - tol * (1.0 + abs(a) + abs(b)) <= x <= max(a, b) + tol * (1.0 + abs(a) + abs(b))


_finite = dict(allow_nan=False, allow_infinity=False)


@settings(max_examples=1500, deadline=None)
@given(m=st.floats(0.01, 50.0, **_finite), psi=st.floats(0.01, 100.0, **_finite),
       dt=st.sampled_from([0.001, 0.002, 0.005]), d0_over=st.floats(0.0, 500.0, **_finite),
       k0=st.floats(0.0, 1000.0, **_finite), dd=st.floats(-300.0, 300.0, **_finite),
       dk=st.floats(-300.0, 300.0, **_finite))
def test_enforce_output_satisfies_both_conditions_and_keeps_the_direction(m, psi, dt, d0_over, k0, dd, dk):
    d0 = max(psi * m, D_MIN) + d0_over                      # the previous state satisfied (1)
    d1 = min(max(d0 + dd, D_MIN), D_MAX)                    # a proposal inside the bounds
    k1 = min(max(k0 + dk, 0.0), K_MAX)
    d, k, violated, feasible = guard.guard_update(d0, k0, d1, k1, "enforce", m, psi, dt, D_MIN, D_MAX, K_MAX)
    assert _holds(d0, k0, d, k, m, psi, dt) and feasible
    assert D_MIN <= d <= D_MAX and 0.0 <= k <= K_MAX
    d_lo = max(psi * m, D_MIN)
    assert _between(d, d0, max(d1, d_lo)) and _between(k, k0, k1)      # toward the proposal, never away
    if not violated:
        assert (d, k) == (d1, k1)
    a = 1.0 - 2.0 * psi * dt
    if a > 0.0:
        if d1 <= d0 and k1 <= k0:                           # pure decreases are always allowed: applied in full
            assert d == pytest.approx(max(d1, d_lo), rel=1e-12, abs=1e-9 * (1.0 + psi * m)) and k == k1
        if k1 == k0 and d1 > d0 and k0 > 1e-6:              # a rise of D alone uses the whole 2 psi K0 dt budget
            assert d - d0 == pytest.approx(min(d1 - d0, 2.0 * dt * k0), rel=1e-9, abs=1e-12)
            assert d > d0                                    # it moves: adaptation is not frozen


def _apply(proposals_d, proposals_k, mode="enforce", m=2.0, psi=1.0, dt=DT):
    d, k = [40.0], [float(proposals_k[0])]
    flags = []
    for dp, kp in zip(proposals_d, proposals_k):
        dn, kn, violated, _ = guard.guard_update(d[-1], k[-1], float(dp), float(kp), mode, m, psi, dt,
                                                 D_MIN, D_MAX, K_MAX)
        d.append(dn)
        k.append(kn)
        flags.append(violated)
    return np.array(d), np.array(k), np.array(flags)


def test_with_k_zero_enforce_lets_d_fall_freely_and_never_rise():
    t = np.arange(5000) * DT
    proposal = 40.0 + 5.0 * np.sin(2.0 * np.pi * 0.5 * t) - 0.5 * t      # wanders both ways, drifts down
    d, k, flags = _apply(proposal, np.zeros_like(t))
    assert np.all(k == 0.0)
    assert np.all(np.diff(d) <= 1e-12)                                    # (2) with K = 0: D' <= 0
    running_min = np.minimum.accumulate(np.concatenate([[40.0], proposal]))
    assert np.allclose(d, running_min, atol=1e-9)                         # every decrease followed
    assert d[-1] < 33.0                                                   # it kept moving to the end
    assert np.array_equal(flags, proposal > d[:-1] + 1e-9)                # counted: the refused rises


def test_with_k_positive_enforce_tracks_within_the_two_psi_k_rate():
    t = np.arange(5000) * DT
    k0, psi = 40.0, 1.0
    slow = 40.0 + 5.0 * np.sin(2.0 * np.pi * 0.5 * t)                   # |D'| <= 15.7 < 2 psi K / psi = 80
    d, _, flags = _apply(slow, np.full_like(t, k0), psi=psi)
    assert np.allclose(d[1:], slow, atol=1e-9) and not flags.any()
    fast = 40.0 + 5.0 * np.sin(2.0 * np.pi * 5.0 * t)                   # |D'| up to 157 > 80
    d, k, flags = _apply(fast, np.full_like(t, k0), psi=psi)
    rise = np.diff(d) / DT
    assert np.max(rise) == pytest.approx(2.0 * k0, rel=1e-9)             # limited exactly at the budget
    assert np.min(rise) < -100.0                                          # falls are not limited
    assert flags.sum() > 100 and np.ptp(d) > 5.0                          # rate-limited, still moving
    margin, rate = d[1:] - psi * 2.0, (np.diff(k) + psi * np.diff(d)) / DT - 2.0 * psi * k[1:]
    assert np.all(margin >= 0.0) and np.all(rate * DT <= 1e-9 * (1.0 + k[1:] + d[1:]))
