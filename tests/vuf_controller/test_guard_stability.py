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
