"""Stability guard for time-varying damping and stiffness (Section 3.3, Eqs. 31-37).

With V = 1/2 (ddx' + psi ddx)^T M (ddx' + psi ddx) + ddx^T zeta(t) ddx and
zeta = K + psi D - psi^2 M, dV/dt <= 0 (for f = u) when

    (1) D >= psi * M                  (psi M - D negative semi-definite)
    (2) K' + psi D' - 2 psi K <= 0     (rate condition)

Per step, with the previous applied (D0, K0) and the proposed (D, K), (2) is checked as
(K - K0)/dt + psi (D - D0)/dt - 2 psi K <= 0, i.e. (1 - 2 psi dt) K + psi D <= K0 + psi D0.

Both modes count the steps whose proposed (D, K) breaks (1) or (2) and flag them (`active`).
`monitor` applies the proposal unchanged.  `enforce` rate-limits the step (`rate_limit`): D is
first raised to max(psi m, d_min) if the proposal is below it (1); then, writing the step as
contributions c_K = (1 - 2 psi dt)(K - K0) and c_D = psi (D - D0) against the budget
b = 2 psi dt K0 (so (2) reads c_K + c_D <= b), the contributions that lower the left side
(decreases of D, of K) are applied in full and the ones that raise it are scaled by one common
lambda in [0, 1) so that (2) holds with equality.  So every step moves D and K from (D0, K0)
toward the proposal, never away from it (no sign of change is flipped, unlike the nearest
point, which can trade an increase of K for a decrease of D that nobody proposed), and a
proposal that is feasible is applied unchanged.  Only when the previous values already broke
(1) (e.g. m or d changed at run time) or K0 < 0 can this fail: then the nearest feasible point
(`project`) is used, and `feasible` says whether the applied values satisfy (1) and (2).

What (2) allows (a property of the conditions, not of this guard): the budget is 2 psi K0 dt
per step, so with K = 0 (the paper's plane and incline, k0 = 0) D may never increase, only
decrease, and K may rise only by what a decrease of D pays (psi dD).  Under enforce D then
follows every decrease of the proposal and no increase: D(t) is the running minimum of the
proposals unless K > 0 gives a budget.  With K > 0 (the sine, k0 = 40) D may rise by up to
2 psi K per second (80 N s/m per s at psi = 1).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Tuple

from vuf_msgs_py.jit import kernel

_TOL = 1e-9
MODES = ("off", "monitor", "enforce")   # guard_kernel's mode codes 0, 1, 2


@kernel
def _max(a, b):
    """Python's max(a, b) (NaN handling included): b only if b > a."""
    return b if b > a else a


@kernel
def _min(a, b):
    """Python's min(a, b): b only if b < a."""
    return b if b < a else a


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


@kernel
def satisfied(d0: float, k0: float, d: float, k: float, m: float, psi: float, dt: float) -> bool:
    """Conditions (1) and (2) for the step (d0, k0) -> (d, k)."""
    scale = 1.0 + abs(k) + psi * abs(d) + abs(k0) + psi * abs(d0)
    rate_ok = (1.0 - 2.0 * psi * dt) * k + psi * d <= k0 + psi * d0 + _TOL * scale
    return d >= psi * m - _TOL * (1.0 + psi * m) and rate_ok


@kernel
def project(d0: float, k0: float, d: float, k: float, m: float, psi: float, dt: float,
            d_min: float, d_max: float, k_max: float) -> Tuple[float, float]:
    """Nearest-feasible (d, k) for the step from (d0, k0): half-plane projection, then bounds."""
    d_lo = _max(psi * m, d_min)
    a = 1.0 - 2.0 * psi * dt
    b = k0 + psi * d0
    d = _min(_max(d, d_lo), d_max)
    if a * k + psi * d > b:
        lam = (a * k + psi * d - b) / (a * a + psi * psi)
        k, d = k - lam * a, d - lam * psi
        if d < d_lo:
            d = d_lo
            k = (b - psi * d) / a if a > 0.0 else 0.0
    if k < 0.0:
        k = 0.0
        if psi * d > b:
            d = _max(b / psi, d_lo)
    return d, _min(k, k_max)


@kernel
def rate_limit(d0: float, k0: float, d: float, k: float, m: float, psi: float, dt: float,
               d_min: float, d_max: float, k_max: float) -> Tuple[float, float]:
    """(d, k) for the step from (d0, k0): the proposal, its increases scaled back to meet (2)."""
    d_lo = _max(psi * m, d_min)
    d = _min(_max(d, d_lo), d_max)
    k = _min(_max(k, 0.0), k_max)
    a = 1.0 - 2.0 * psi * dt
    c_k = a * (k - k0)
    c_d = psi * (d - d0)
    budget = 2.0 * psi * dt * k0
    if c_k + c_d <= budget:
        return d, k
    rising = (c_k if c_k > 0.0 else 0.0) + (c_d if c_d > 0.0 else 0.0)
    falling = (c_k if c_k < 0.0 else 0.0) + (c_d if c_d < 0.0 else 0.0)
    lam = (budget - falling) / rising
    lam = 0.0 if lam < 0.0 else lam
    if c_k > 0.0:
        k = k0 + lam * (k - k0)
    if c_d > 0.0:
        d = d0 + lam * (d - d0)
    return d, k


def guard_update(d0: float, k0: float, d: float, k: float, mode: str, m: float, psi: float,
                 dt: float, d_min: float, d_max: float, k_max: float) -> Tuple[float, float, bool, bool]:
    """Kernel of `step`: (d, k, violated, feasible); mode one of `MODES`."""
    return guard_kernel(d0, k0, d, k, MODES.index(mode), m, psi, dt, d_min, d_max, k_max)


@kernel
def guard_kernel(d0, k0, d, k, mode, m, psi, dt, d_min, d_max, k_max):
    """`guard_update` with the mode's code (0 off, 1 monitor, 2 enforce)."""
    if mode == 0:
        return d, k, False, True
    # `satisfied`, inlined: this runs every control period
    scale = 1.0 + abs(k) + psi * abs(d) + abs(k0) + psi * abs(d0)
    if d >= psi * m - _TOL * (1.0 + psi * m) and \
            (1.0 - 2.0 * psi * dt) * k + psi * d <= k0 + psi * d0 + _TOL * scale:
        return d, k, False, True
    if mode == 1:
        return d, k, True, False
    dp, kp = rate_limit(d0, k0, d, k, m, psi, dt, d_min, d_max, k_max)
    if satisfied(d0, k0, dp, kp, m, psi, dt):
        return dp, kp, True, True
    dp, kp = project(d0, k0, d, k, m, psi, dt, d_min, d_max, k_max)
    return dp, kp, True, satisfied(d0, k0, dp, kp, m, psi, dt)


def step(state: GuardState, proposal: Tuple[float, float], params, dt: float) -> Tuple[GuardState, GuardOutput]:
    """Guard one proposed (d, k); `params` gives guard_mode, guard_psi, m, d_min, d_max, k_max."""
    d, k, violated, feasible = guard_update(state.d_prev, state.k_prev, proposal[0], proposal[1],
                                          params.guard_mode, params.m, params.guard_psi, dt,
                                          params.d_min, params.d_max, params.k_max)
    return GuardState(d, k, state.violations + int(violated)), GuardOutput(d, k, violated, feasible)
