"""Stability guard for time-varying damping and stiffness (Section 3.3, Eqs. 31-37).

With V = 1/2 (ddx' + psi ddx)^T M (ddx' + psi ddx) + ddx^T zeta(t) ddx and
zeta = K + psi D - psi^2 M, dV/dt <= 0 (for f = u) when

    (1) D >= psi * M                  (psi M - D negative semi-definite)
    (2) K' + psi D' - 2 psi K <= 0     (rate condition)

Per step, with the previous applied (D0, K0) and the proposed (D, K), (2) is checked as
(K - K0)/dt + psi (D - D0)/dt - 2 psi K <= 0, i.e. (1 - 2 psi dt) K + psi D <= K0 + psi D0.

Both modes count the steps whose proposed (D, K) breaks (1) or (2) and flag them (`active`).
`monitor` applies the proposal unchanged; `enforce` projects it onto the feasible set: first
D >= max(psi m, d_min), then onto the half-plane (2), then back onto the bounds (D first,
K >= 0).  Only when the previous values already broke (1) (e.g. m or d changed at run time)
can the projection fail; `feasible` says whether the applied values satisfy (1) and (2).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Tuple

_TOL = 1e-9


@dataclass(frozen=True)
class GuardState:
    d_prev: float
    k_prev: float
    violations: int = 0


@dataclass(frozen=True)
class GuardOutput:
    d: float
    k: float
    violated: bool   # the proposal broke (1) or (2): counted; flagged in both modes
    feasible: bool   # the applied (d, k) satisfy (1) and (2)


def satisfied(d0: float, k0: float, d: float, k: float, m: float, psi: float, dt: float) -> bool:
    """Conditions (1) and (2) for the step (d0, k0) -> (d, k)."""
    scale = 1.0 + abs(k) + psi * abs(d) + abs(k0) + psi * abs(d0)
    rate_ok = (1.0 - 2.0 * psi * dt) * k + psi * d <= k0 + psi * d0 + _TOL * scale
    return d >= psi * m - _TOL * (1.0 + psi * m) and rate_ok


def project(d0: float, k0: float, d: float, k: float, m: float, psi: float, dt: float,
            d_min: float, d_max: float, k_max: float) -> Tuple[float, float]:
    """Nearest-feasible (d, k) for the step from (d0, k0): half-plane projection, then bounds."""
    d_lo = max(psi * m, d_min)
    a = 1.0 - 2.0 * psi * dt
    b = k0 + psi * d0
    d = min(max(d, d_lo), d_max)
    if a * k + psi * d > b:
        lam = (a * k + psi * d - b) / (a * a + psi * psi)
        k, d = k - lam * a, d - lam * psi
        if d < d_lo:
            d = d_lo
            k = (b - psi * d) / a if a > 0.0 else 0.0
    if k < 0.0:
        k = 0.0
        if psi * d > b:
            d = max(b / psi, d_lo)
    return d, min(k, k_max)


def guard_update(d0: float, k0: float, d: float, k: float, mode: str, m: float, psi: float,
                 dt: float, d_min: float, d_max: float, k_max: float) -> Tuple[float, float, bool, bool]:
    """Kernel of `step`: (d, k, violated, feasible)."""
    if mode == "off":
        return d, k, False, True
    # `satisfied`, inlined: this runs every control period
    scale = 1.0 + abs(k) + psi * abs(d) + abs(k0) + psi * abs(d0)
    if d >= psi * m - _TOL * (1.0 + psi * m) and \
            (1.0 - 2.0 * psi * dt) * k + psi * d <= k0 + psi * d0 + _TOL * scale:
        return d, k, False, True
    if mode == "monitor":
        return d, k, True, False
    dp, kp = project(d0, k0, d, k, m, psi, dt, d_min, d_max, k_max)
    return dp, kp, True, satisfied(d0, k0, dp, kp, m, psi, dt)


def step(state: GuardState, proposal: Tuple[float, float], params, dt: float) -> Tuple[GuardState, GuardOutput]:
    """Guard one proposed (d, k); `params` gives guard_mode, guard_psi, m, d_min, d_max, k_max."""
    d, k, violated, feasible = guard_update(state.d_prev, state.k_prev, proposal[0], proposal[1],
                                          params.guard_mode, params.m, params.guard_psi, dt,
                                          params.d_min, params.d_max, params.k_max)
    return GuardState(d, k, state.violations + int(violated)), GuardOutput(d, k, violated, feasible)
